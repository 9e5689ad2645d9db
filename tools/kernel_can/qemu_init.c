/*
 * PID 1 of the QEMU route's initramfs: load the 9p modules, mount the host's root, hand over.
 *
 * Debian's kernel has virtio-pci and 9p as modules, so the host's "/" (shared by QEMU as the 9p
 * tag "hostroot") can only be mounted after they are loaded. This program loads every module in
 * /modules in name order (the runner numbers them in dependency order), mounts the share on /root,
 * chroots into it and executes the shell script named by the kernel argument auv_init=PATH (the
 * kernel hands unknown "key=value" arguments to init as environment variables), which then does
 * what the User-Mode Linux guest's init does. Static, so the initramfs needs nothing else.
 */
#define _GNU_SOURCE
#include <dirent.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mount.h>
#include <sys/reboot.h>
#include <sys/syscall.h>
#include <unistd.h>

static void fail(const char *what)
{
    perror(what);
    sync();
    reboot(RB_POWER_OFF);
    _exit(1);
}

static int by_name(const struct dirent **a, const struct dirent **b)
{
    return strcmp((*a)->d_name, (*b)->d_name);
}

static void load_modules(void)
{
    struct dirent **names;
    int n = scandir("/modules", &names, NULL, by_name);
    char path[512];

    if (n < 0)
        fail("scandir /modules");
    for (int i = 0; i < n; i++) {
        if (names[i]->d_name[0] == '.')
            continue;
        snprintf(path, sizeof path, "/modules/%s", names[i]->d_name);
        int fd = open(path, O_RDONLY | O_CLOEXEC);
        if (fd < 0 || syscall(SYS_finit_module, fd, "", 0) != 0)
            fail(path);
        close(fd);
    }
}

int main(void)
{
    const char *script = getenv("auv_init");

    if (!script)
        fail("no auv_init= on the kernel command line");
    mount("devtmpfs", "/dev", "devtmpfs", 0, NULL);
    load_modules();
    if (mount("hostroot", "/root", "9p", 0, "trans=virtio,version=9p2000.L,msize=512000,access=client") != 0)
        fail("mount 9p hostroot");
    if (chdir("/root") != 0 || chroot(".") != 0 || chdir("/") != 0)
        fail("chroot /root");
    execl("/bin/sh", "sh", script, (char *)NULL);
    fail("exec /bin/sh");
    return 1;
}
