"""The kernel-CAN runner's choice of route, without needing any route to work.

The routes' probes are replaced by fakes that pass or fail in every pattern; what is checked is the
runner's decision and what it tells the user. The parts that run for real here are cheap: the
XSAVE probe and shim built by the machine's compiler, and the floating-point digests.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import kernel_can_run  # noqa: E402
from kernel_can import cbuild, fp_check, routes, uml  # noqa: E402


class FakeRoute:
    def __init__(self, name: str, reason: str | None, rc: int = 0) -> None:
        self.name, self.reason, self.rc = name, reason, rc
        self.probed = self.ran = 0

    def probe(self) -> str | None:
        self.probed += 1
        return self.reason

    def run(self, cmd: list[str], timeout: float) -> int:
        self.ran += 1
        return self.rc


def three(*reasons: str | None) -> list[FakeRoute]:
    return [FakeRoute(n, r) for n, r in zip(("native", "uml", "qemu"), reasons)]


@pytest.mark.parametrize("reasons, chosen", [
    ((None, None, None), "native"),
    (("no AF_CAN", None, None), "uml"),
    (("no AF_CAN", "panics at boot", None), "qemu"),
    (("no AF_CAN", "panics at boot", "no kernel"), None),
])
def test_the_first_route_whose_probe_passes_is_chosen(reasons, chosen):
    rs = three(*reasons)
    choice = routes.choose_route(rs)
    assert (choice.route.name if choice.route else None) == chosen
    assert len(choice.lines) == 3                        # one line per route, always
    for r, line in zip(rs, choice.lines):
        assert line.startswith(f"route {r.name}: ")
        if r.reason is not None and r.probed:
            assert r.reason in line                      # the reason it was skipped is printed
    # routes after the chosen one are never probed (a guest probe costs a boot)
    after = [r for r in rs[[r.name for r in rs].index(chosen) + 1:]] if chosen else []
    assert all(r.probed == 0 for r in after)
    assert all("not tried" in ln for ln in choice.lines[len(rs) - len(after):])


def test_a_forced_route_is_the_only_one_probed_and_never_falls_back():
    rs = three(None, "panics at boot", None)
    choice = routes.choose_route(rs, forced="uml")
    assert choice.route is None
    assert [r.probed for r in rs] == [0, 1, 0]
    assert "skipped (AUV_KERNEL_CAN_ROUTE=uml)" in choice.lines[0]
    assert "panics at boot" in choice.lines[1]

    choice = routes.choose_route(three(None, None, None), forced="qemu")
    assert choice.route.name == "qemu" and "forced" in choice.lines[2]


def test_an_unknown_forced_route_is_refused_with_the_known_names():
    choice = routes.choose_route(three(None, None, None), forced="kvm")
    assert choice.route is None and "native, uml, qemu" in choice.report()


def test_runner_exits_3_with_every_reason_when_no_route_works(monkeypatch, capsys):
    rs = three("no AF_CAN", "panics at boot", "no kernel")
    monkeypatch.setattr(kernel_can_run, "all_routes", lambda python: rs)
    monkeypatch.delenv(routes.ROUTE_ENV, raising=False)
    assert kernel_can_run.main(["--", "true"]) == kernel_can_run.RC_NO_ROUTE
    out = capsys.readouterr()
    for reason in ("no AF_CAN", "panics at boot", "no kernel"):
        assert reason in out.out
    assert "did not run" in out.err
    assert all(r.ran == 0 for r in rs)


def test_runner_returns_the_commands_status_from_the_chosen_route(monkeypatch):
    rs = [FakeRoute("native", "no AF_CAN"), FakeRoute("uml", None, rc=7), FakeRoute("qemu", None)]
    monkeypatch.setattr(kernel_can_run, "all_routes", lambda python: rs)
    assert kernel_can_run.main(["--route", "uml", "--", "true"]) == 7
    assert [r.ran for r in rs] == [0, 1, 0]


def test_the_xsave_shim_is_needed_only_when_the_host_area_is_larger_than_umls():
    assert uml.xsave_shim_needed(11008)          # AMX: Sapphire Rapids and later
    assert not uml.xsave_shim_needed(2696)       # the size UML hands the kernel
    assert not uml.xsave_shim_needed(832)


def test_xsave_probe_and_shim_build_from_source_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AUV_KERNEL_CAN_CACHE", str(tmp_path))
    size = uml.host_xstate_bytes()
    assert size >= 576                           # legacy area + XSAVE header at least
    so = cbuild.build("uml_xsave_fix.c", "uml_xsave_fix.so", ["-O2", "-shared", "-fPIC", "-ldl"])
    assert so.is_relative_to(tmp_path) and so.stat().st_size > 0
    mtime = so.stat().st_mtime_ns
    assert cbuild.build("uml_xsave_fix.c", "uml_xsave_fix.so", ["-O2", "-shared", "-fPIC", "-ldl"]) == so
    assert so.stat().st_mtime_ns == mtime        # reused, not rebuilt


def test_fp_check_is_deterministic_and_a_differing_guest_fails_loudly():
    host = fp_check.digests()
    assert set(host) == {"thread-0", "thread-1", "thread-2", "process-0", "process-1"}
    assert fp_check.digests() == host            # same inputs, same bits, threads and processes alike
    assert routes.fp_mismatch(host, (json.dumps(host) + "\n").encode()) is None
    broken = dict(host, **{"process-1": "0" * 64})
    reason = routes.fp_mismatch(host, json.dumps(broken).encode())
    assert reason and "process-1" in reason and "register restore" in reason
    assert "no digests" in routes.fp_mismatch(host, b"Segmentation fault\n")


@pytest.mark.parametrize("cpuinfo, device, pvm, expected", [
    ("flags : fpu vmx sse2", True, False, True),     # Intel VT-x
    ("flags : fpu svm sse2", True, False, True),     # AMD-V
    ("flags : fpu sse2 avx", True, True, False),     # these machines: /dev/kvm is kvm_pvm
    ("flags : fpu vmx sse2", True, True, False),     # the paravirtual module boots no stock kernel
    ("flags : fpu vmx sse2", False, False, False),   # no device
])
def test_qemu_uses_kvm_only_when_it_is_hardware_kvm(cpuinfo, device, pvm, expected):
    from kernel_can import qemu

    assert qemu.hardware_kvm(cpuinfo, device, pvm) is expected


def test_the_initramfs_is_a_valid_newc_archive_in_load_order(tmp_path):
    from kernel_can import qemu

    entry = qemu._cpio_entry("modules/00-virtio.ko", 0o100644, b"abc")
    assert entry.startswith(b"070701") and len(entry) % 4 == 0
    assert int(entry[6 + 6 * 8:6 + 7 * 8], 16) == 3                  # c_filesize
    assert entry[110:110 + len("modules/00-virtio.ko")] == b"modules/00-virtio.ko"
    assert qemu.ROOT_MODULES.index("9pnet") < qemu.ROOT_MODULES.index("9pnet_virtio") < qemu.ROOT_MODULES.index("9p")


def test_the_environment_variable_forces_a_route_and_a_failing_one_is_an_error(monkeypatch, capsys):
    rs = [FakeRoute("native", None), FakeRoute("uml", "panics at boot"), FakeRoute("qemu", None)]
    monkeypatch.setattr(kernel_can_run, "all_routes", lambda python: rs)
    monkeypatch.setenv(routes.ROUTE_ENV, "uml")
    assert kernel_can_run.main(["--", "true"]) == kernel_can_run.RC_NO_ROUTE
    assert [r.probed for r in rs] == [0, 1, 0] and all(r.ran == 0 for r in rs)   # no fall-back to native
    assert "panics at boot" in capsys.readouterr().out
