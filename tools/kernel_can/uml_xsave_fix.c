/*
 * LD_PRELOAD shim for Debian's User-Mode Linux on hosts whose XSAVE area is larger than UML's.
 *
 * UML restores a process's FPU state with ptrace(PTRACE_SETREGSET, pid, NT_X86_XSTATE, iov) and a
 * fixed iov_len (2696 bytes in Debian's 6.1 build). The host kernel accepts that request only with
 * a buffer of exactly its full XSAVE size (11008 bytes once AMX tile state exists, Intel Sapphire
 * Rapids and later) and answers EFAULT otherwise, so UML panics at boot with
 * "ptrace set fp regs failed, errno = 14".
 *
 * This shim wraps glibc's ptrace(): on such a short SETREGSET it reads the tracee's full state
 * (GETREGSET with a large buffer), lays UML's bytes over the front of it, and writes the full
 * buffer back. The front holds the legacy area, the XSAVE header and every component UML knows;
 * the components beyond it (AMX tiles) keep the tracee's own values, which UML never uses. Every
 * other request passes through unchanged.
 *
 * Built with -DXSAVE_PROBE it is instead a program that prints the host's ptrace XSTATE size in
 * bytes, which the runner compares with UML's to decide whether the shim is needed at all.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/ptrace.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef NT_X86_XSTATE
#define NT_X86_XSTATE 0x202
#endif

/* Larger than any XSAVE area of today's CPUs (AMX: 11008 bytes); the kernel trims iov_len. */
#define FULL_XSAVE_MAX (64 * 1024)

#ifndef XSAVE_PROBE

typedef long (*ptrace_fn)(int, pid_t, void *, void *);

static unsigned char full_state[FULL_XSAVE_MAX] __attribute__((aligned(64)));
static volatile int full_state_busy;

static ptrace_fn real_ptrace(void)
{
    static ptrace_fn fn;
    if (!fn)
        fn = (ptrace_fn)dlsym(RTLD_NEXT, "ptrace");
    return fn;
}

static long set_short_xstate(ptrace_fn call, pid_t pid, void *addr, struct iovec *iov)
{
    struct iovec full = { full_state, sizeof full_state };
    long rc;

    while (__atomic_test_and_set(&full_state_busy, __ATOMIC_ACQUIRE))
        ; /* UML's ptrace calls come from one host thread at a time; this only guards the buffer */
    rc = call(PTRACE_GETREGSET, pid, addr, &full);
    if (rc == 0 && full.iov_len > iov->iov_len) {
        memcpy(full_state, iov->iov_base, iov->iov_len);
        rc = call(PTRACE_SETREGSET, pid, addr, &full);
    } else {
        rc = call(PTRACE_SETREGSET, pid, addr, iov);
    }
    __atomic_clear(&full_state_busy, __ATOMIC_RELEASE);
    return rc;
}

long ptrace(enum __ptrace_request request, ...)
{
    va_list ap;
    pid_t pid;
    void *addr, *data;
    ptrace_fn call = real_ptrace();

    va_start(ap, request);
    pid = va_arg(ap, pid_t);
    addr = va_arg(ap, void *);
    data = va_arg(ap, void *);
    va_end(ap);
    if (!call) {
        errno = ENOSYS;
        return -1;
    }
    if (request == PTRACE_SETREGSET && (unsigned long)addr == NT_X86_XSTATE && data)
        return set_short_xstate(call, pid, addr, (struct iovec *)data);
    return call(request, pid, addr, data);
}

#else /* XSAVE_PROBE */

static unsigned char probe_state[FULL_XSAVE_MAX] __attribute__((aligned(64)));

int main(void)
{
    struct iovec iov = { probe_state, sizeof probe_state };
    int status;
    pid_t child = fork();

    if (child < 0)
        return 2;
    if (child == 0) {
        ptrace(PTRACE_TRACEME, 0, NULL, NULL);
        raise(SIGSTOP);
        _exit(0);
    }
    waitpid(child, &status, 0);
    if (ptrace(PTRACE_GETREGSET, child, (void *)NT_X86_XSTATE, &iov) != 0) {
        perror("ptrace(PTRACE_GETREGSET, NT_X86_XSTATE)");
        kill(child, SIGKILL);
        return 1;
    }
    printf("%zu\n", iov.iov_len);
    kill(child, SIGKILL);
    waitpid(child, &status, 0);
    return 0;
}

#endif
