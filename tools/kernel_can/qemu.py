"""The QEMU route: Debian's own kernel in QEMU, the host's ``/`` shared over 9p.

The last resort where neither the host kernel nor User-Mode Linux gives a ``vcan0``. Debian's
``linux-image-*-amd64`` has vcan, can-raw, can-bcm and 9p as modules. ``python3
tools/kernel_can/qemu.py --fetch-kernel`` (``.ci/run`` does it) downloads that package with
``apt-get download`` and keeps only the kernel and the modules the guest needs, with their
``modules.dep``, in the cache. The initramfs is built here, from ``qemu_init.c`` (static, by the
machine's C compiler) and those modules; its PID 1 mounts the 9p share and runs the same init
script as the UML guest.

Acceleration: hardware KVM only when ``/dev/kvm`` is a real one (``vmx`` or ``svm`` in the CPU
flags and not the paravirtual ``kvm_pvm`` module, which runs only specially built kernels);
otherwise software emulation (TCG, ``-cpu max`` so numpy finds the instructions it needs).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

if __package__ in (None, ""):   # run as a script: python3 tools/kernel_can/qemu.py --fetch-kernel
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    __package__ = "kernel_can"

from . import cbuild, guest  # noqa: E402
from .routes import GuestRoute  # noqa: E402

# Modules the guest loads from its initramfs (to mount the 9p root), in dependency order ...
ROOT_MODULES = ("virtio_ring", "virtio", "virtio_pci_modern_dev", "virtio_pci_legacy_dev", "virtio_pci",
                "9pnet", "9pnet_virtio", "netfs", "fscache", "9p")
# ... and the ones its init script loads with modprobe once the root is mounted.
CAN_MODULES = ("vcan", "can-raw", "can-bcm")


def kernel_cache() -> Path:
    return cbuild.cache_dir() / "debian-kernel"


def installed_kernel() -> tuple[Path, str] | None:
    """(folder, version) of the fetched kernel: folder/vmlinuz and folder/lib/modules/<version>."""
    root = kernel_cache()
    if not root.is_dir():
        return None
    for d in sorted(root.iterdir(), reverse=True):
        mods = d / "lib" / "modules"
        if (d / "vmlinuz").exists() and mods.is_dir():
            versions = [v.name for v in mods.iterdir() if (v / "modules.dep").exists()]
            if versions:
                return d, versions[0]
    return None


def _module_paths(tree: Path, version: str, names: tuple[str, ...]) -> list[Path]:
    """The .ko files ``names`` need, dependencies first (modprobe --show-depends)."""
    paths: list[Path] = []
    for name in names:
        out = subprocess.run(["modprobe", "-d", str(tree), "-S", version, "--show-depends", name],
                             capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            p = Path(line.split()[1]) if line.startswith("insmod ") else None
            if p and p not in paths:
                paths.append(p)
    return paths


def fetch_kernel(package: str = "linux-image-amd64") -> Path:
    """Download Debian's kernel package and keep the kernel and the guest's modules in the cache."""
    with tempfile.TemporaryDirectory(prefix="debian-kernel-") as tmp:
        subprocess.run(["apt-get", "download", package], cwd=tmp, check=True, capture_output=True)
        deb = next(Path(tmp).glob("*.deb"))
        dep = subprocess.run(["dpkg-deb", "-f", str(deb), "Depends"], capture_output=True, text=True, check=True)
        real = dep.stdout.split(",")[0].split()[0].strip()
        if real.startswith("linux-image-"):   # the meta package names the versioned one
            deb.unlink()
            subprocess.run(["apt-get", "download", real], cwd=tmp, check=True, capture_output=True)
            deb = next(Path(tmp).glob("*.deb"))
        full = Path(tmp) / "x"
        subprocess.run(["dpkg-deb", "-x", str(deb), str(full)], check=True)
        version = next((full / "lib" / "modules").iterdir()).name
        subprocess.run(["depmod", "-b", str(full), version], check=True)
        dest = kernel_cache() / version
        shutil.rmtree(dest, ignore_errors=True)
        mods = dest / "lib" / "modules" / version
        for ko in _module_paths(full, version, ROOT_MODULES + CAN_MODULES):
            target = mods / ko.relative_to(full / "lib" / "modules" / version)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ko, target)
        for f in (full / "lib" / "modules" / version).glob("modules.[bo]*"):   # builtin*, order
            shutil.copy2(f, mods / f.name)
        subprocess.run(["depmod", "-b", str(dest), version], check=True)
        shutil.copy2(next((full / "boot").glob("vmlinuz-*")), dest / "vmlinuz")
    return dest


def _cpio_entry(name: str, mode: int, data: bytes = b"") -> bytes:
    """One entry of a "newc" cpio archive, the initramfs format."""
    fields = (0, mode, 0, 0, 1, 0, len(data), 0, 0, 0, 0, len(name) + 1, 0)
    head = b"070701" + b"".join(b"%08X" % f for f in fields) + name.encode() + b"\0"
    pad = lambda b: b + b"\0" * (-len(b) % 4)  # noqa: E731
    return pad(head) + pad(data)


def build_initramfs(kernel_dir: Path, version: str) -> Path:
    """The initramfs: the static init and the root modules, numbered in load order; cached."""
    init = cbuild.build("qemu_init.c", "qemu_init", ["-O2", "-static"])
    mods = _module_paths(kernel_dir, version, ROOT_MODULES)
    key = hashlib.sha256(init.read_bytes() + "".join(map(str, mods)).encode()).hexdigest()[:16]
    target = cbuild.cache_dir() / f"initramfs-{version}-{key}.cpio"
    if target.exists():
        return target
    parts = [_cpio_entry(d, 0o40755) for d in ("dev", "root", "modules")]
    parts.append(_cpio_entry("init", 0o100755, init.read_bytes()))
    parts += [_cpio_entry(f"modules/{i:02d}-{p.name}", 0o100644, p.read_bytes()) for i, p in enumerate(mods)]
    parts.append(_cpio_entry("TRAILER!!!", 0))
    tmp = target.with_name(target.name + f".tmp{os.getpid()}")
    tmp.write_bytes(b"".join(parts))
    tmp.replace(target)
    return target


def hardware_kvm(cpuinfo: str | None = None, kvm_device: bool | None = None, pvm_loaded: bool | None = None) -> bool:
    """True when /dev/kvm is hardware virtualisation that boots a stock kernel.

    The arguments default to this machine's (``/proc/cpuinfo``, ``/dev/kvm``, ``/sys/module/kvm_pvm``).
    """
    if kvm_device is None:
        kvm_device = os.path.exists("/dev/kvm")
    if pvm_loaded is None:
        pvm_loaded = Path("/sys/module/kvm_pvm").exists()
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            cpuinfo = ""
    flags = set(cpuinfo.split())
    return kvm_device and not pvm_loaded and bool(flags & {"vmx", "svm"})


class QemuRoute(GuestRoute):
    name = "qemu"
    probe_timeout_s = 180.0   # software emulation: boot 8-9 s, the numpy check tens of seconds

    def __init__(self, python: str) -> None:
        super().__init__(python)
        self.binary = shutil.which("qemu-system-x86_64")
        self.kernel: tuple[Path, str] | None = None
        self.initrd: Path | None = None

    def _missing(self) -> str | None:
        if not self.binary:
            return "qemu-system-x86_64 not found (apt-get install --no-install-recommends qemu-system-x86)"
        self.kernel = installed_kernel()
        if not self.kernel:
            return f"no Debian kernel in {kernel_cache()} (python3 tools/kernel_can/qemu.py --fetch-kernel)"
        try:
            self.initrd = build_initramfs(*self.kernel)
        except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
            return f"cannot build the initramfs: {exc}"
        return None

    def _modroot(self) -> Path | None:
        return self.kernel[0] if self.kernel else None

    def _pre_mount(self) -> str:
        return "mount -t devtmpfs devtmpfs /dev"   # the guest's own devices, not the host's nodes over 9p

    def _argv(self, work: guest.GuestWorkdir, init: Path) -> tuple[list[str], dict[str, str]]:
        kernel_dir, _ = self.kernel
        accel = ["-accel", "kvm", "-cpu", "host"] if hardware_kvm() else ["-accel", "tcg,thread=multi", "-cpu", "max"]
        argv = [self.binary, *accel, "-smp", "2", "-m", "1536", "-nodefaults", "-no-user-config",
                "-display", "none", "-serial", "stdio", "-no-reboot",
                "-kernel", str(kernel_dir / "vmlinuz"), "-initrd", str(self.initrd),
                "-append", f"console=ttyS0 rdinit=/init auv_init={init} quiet panic=-1",
                "-virtfs", "local,path=/,mount_tag=hostroot,security_model=passthrough,multidevs=remap"]
        return argv, dict(os.environ)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Prepare the QEMU route of the kernel CAN runner.")
    ap.add_argument("--fetch-kernel", action="store_true", help="download Debian's kernel into the cache")
    if ap.parse_args().fetch_kernel:
        print(f"qemu route: kernel in {fetch_kernel()}")
