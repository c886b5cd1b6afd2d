"""Helpers the test modules share: the tool policy (skip on a developer machine, fail under CI=true,
where tools/install_ci_deps.sh installs every tool) and the C warning flags of the firmware, read
from firmware/Makefile so that the tests compile the C exactly as strictly as the build does."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NoReturn

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE_MAKEFILE = ROOT / "firmware" / "Makefile"


def in_ci() -> bool:
    """CI=true, or inside the SocketCAN VM of make test-vcan: every tool must be there."""
    return os.environ.get("CI", "").lower() == "true" or os.environ.get("ASEHA_IN_VM") == "1"


def missing(reason: str) -> NoReturn:
    """Skip on a developer machine; fail under CI=true (or in the VM), where the tool must be installed."""
    if in_ci():
        pytest.fail(f"{reason} (CI=true or in the VM: it must be there, see tools/install_ci_deps.sh)")
    pytest.skip(reason)


def require_tool(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        missing(f"`{tool}` not on PATH (Debian packages: see tools/install_ci_deps.sh)")
    return path


def c_compiler(*names: str) -> str:
    """The first of ``names`` (default cc, gcc) on PATH, or ``missing``."""
    for name in names or ("cc", "gcc"):
        path = shutil.which(name)
        if path is not None:
            return path
    missing(f"no C compiler ({' or '.join(names or ('cc', 'gcc'))}) on PATH")


def makefile_flags(variable: str, makefile: Path = FIRMWARE_MAKEFILE) -> list[str]:
    """The words of a simple ``VAR := ...`` assignment of firmware/Makefile."""
    m = re.search(rf"^{re.escape(variable)}\s*:?=\s*(.*)$", makefile.read_text(), re.MULTILINE)
    if m is None:
        raise LookupError(f"{makefile} assigns no {variable}")
    return m.group(1).split()


C_WARN = makefile_flags("WARN")  # -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion ...
SANITIZE = ["-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all"]


def run_sanitized_c(tmp: Path, name: str, sources: list[Path], includes: list[Path], extra: list[str]) -> int:
    """Build the plain-C check program ``name`` from ``sources`` under ASan and UBSan (plus the
    ``extra`` flags; a compiler without their runtimes is ``missing``), run it, and give the number
    of checks it passed: its last line must be "<name>: N passed, 0 failed", with no sanitizer
    report and exit status 0."""
    cc = c_compiler("gcc", "cc")
    exe = tmp / name
    args = [cc, *C_WARN, *SANITIZE, *extra, "-O1", "-g", "-fno-omit-frame-pointer", "-ffp-contract=off"]
    args += [f"-I{d}" for d in includes] + [str(f) for f in sources] + ["-lm", "-o", str(exe)]
    proc = subprocess.run(args, capture_output=True, text=True, check=False)
    if proc.returncode != 0 and ("asan" in proc.stderr or "ubsan" in proc.stderr):
        missing("the C compiler lacks the sanitizer runtimes (libasan, libubsan)")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "print_stacktrace=1"}
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=False, env=env, timeout=300)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    m = re.fullmatch(rf"{name}: (\d+) passed, (\d+) failed", run.stdout.strip().splitlines()[-1])
    assert m is not None and m.group(2) == "0", out
    assert "runtime error" not in out and "AddressSanitizer" not in out, out
    return int(m.group(1))


@pytest.fixture(scope="session")
def remote_channel() -> Iterator[str]:
    """A python-can-remote server on 127.0.0.1 (a bus several processes share on a machine
    without kernel CAN); its channel for ``can.Bus(interface="remote", channel=...)``."""
    import can

    try:
        import can_remote  # noqa: F401
    except ImportError:
        missing("python-can-remote not installed (a test dependency: pip install -e '.[test]')")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    srv = subprocess.Popen(
        [sys.executable, "-m", "can_remote", "-H", "127.0.0.1", "-p", str(port), "-i", "virtual", "-c", "shared"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        channel = f"127.0.0.1:{port}"
        deadline = time.monotonic() + 20.0
        while True:
            try:
                can.Bus(interface="remote", channel=channel).shutdown()
                break
            except Exception:
                if time.monotonic() > deadline or srv.poll() is not None:
                    pytest.fail("python-can-remote server did not start")
                time.sleep(0.2)
        yield channel
    finally:
        srv.terminate()
        srv.wait(10)


def host_firmware() -> Any:
    """The host library with the bench's C helpers (``bench.host_c``), or ``missing`` without a
    C compiler (gcc is one of the two things the project needs)."""
    from ecu_emulator.bench import host_c

    f = host_c.load()
    if f is None:
        missing("no C compiler: the host library with the bench's C helpers cannot be built")
    return f
