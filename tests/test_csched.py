"""The C scheduler (``canbus/csched.c``) against the Python reference (``vtime.Scheduler``): the
same random programs of events (ties of time and priority, reserved keys, the after-instant
action, events run inline through ``next_is``, a re-armed timer, queries) give the same sequence
of events on both, an action's exception leaves both in the same state, and a scheduler held in a cycle with
its actions is collected. A source that does not compile, and a bad ``ASEHA_SCHED``, are one
line each."""

from __future__ import annotations

import gc
import os
import random
import subprocess
import sys
import sysconfig
import weakref
from pathlib import Path
from typing import Any

import pytest
from conftest import c_compiler, missing

from ecu_emulator.canbus import csched, vtime
from ecu_emulator.canbus.vtime import PRIO_ARB, PRIO_BUS, EventScheduler, Scheduler

ROOT = Path(__file__).resolve().parents[1]


def c_scheduler_type() -> Any:
    try:
        return csched.scheduler_type()
    except csched.SchedulerBuildError as exc:
        missing(f"the C scheduler cannot be built here: {exc}")


class Program:
    """A seeded random program: every action logs what it sees and queues more events, with
    the same random draws on any scheduler that runs the same events in the same order."""

    def __init__(self, sched: EventScheduler, seed: int) -> None:
        self.s = sched
        self.rng = random.Random(seed)
        self.log: list[tuple[Any, ...]] = []
        self.keys: list[int] = []
        self.after_pending = False
        self.n = 0
        # re-armed timers (vtime.Timer, or the C one on the C scheduler); their due times never
        # move earlier, as the nodes' do not
        self.timers = [vtime.new_timer(sched, self.fired(i), self.rng.randrange(4)) for i in range(3)]
        self.last_due = [0, 0, 0]

    def action(self, label: int) -> Any:
        def run(t: int) -> None:
            self.log.append(("run", label, t, self.s.now_us, self.s.limit_us))
            self.step(t)

        return run

    def after(self, t: int) -> None:
        self.after_pending = False
        self.log.append(("after", t, self.s.now_us))
        self.step(t)

    def fired(self, i: int) -> Any:
        def run(t: int) -> None:
            self.log.append(("timer", i, t, self.s.now_us, self.timers[i].armed))
            self.step(t)

        return run

    def queue(self, t: int) -> None:
        r = self.rng
        self.n += 1
        self.s.at(t + r.choice((0, 0, 1, 2, 7)), self.action(self.n), r.randrange(4))

    def step(self, t: int) -> None:
        r, s = self.rng, self.s
        for _ in range(r.choice((0, 1, 1, 2, 2, 3))):
            if self.n < 400:
                self.queue(t)
        if r.random() < 0.3:
            self.keys.append(s.reserve())
        if self.keys and r.random() < 0.4:
            self.n += 1
            s.at_reserved(t + r.choice((0, 3, 5)), self.action(self.n), r.randrange(4), self.keys.pop(0))
        if not self.after_pending and r.random() < 0.3:
            self.after_pending = True
            s.after_instant(self.after)
        if r.random() < 0.5:
            i = r.randrange(3)
            self.last_due[i] = max(self.last_due[i], t + r.choice((0, 1, 2, 7)))
            self.timers[i].arm(self.last_due[i])
        q_t, q_p = t + r.choice((0, 1, 2)), r.randrange(4)
        armed = tuple(tm.armed for tm in self.timers)
        self.log.append(("due", q_t, q_p, s.nothing_due(q_t, q_p), s.next_is(q_t, q_p), armed))
        if self.n < 400 and r.random() < 0.3:
            end, prio = t + r.choice((0, 1, 4)), r.choice((PRIO_BUS, PRIO_ARB))
            if s.next_is(end, prio):  # what the medium does with a frame's end
                self.n += 1
                s.now_us = end
                self.action(self.n)(end)

    def run(self) -> list[tuple[Any, ...]]:
        for k in range(4):
            self.s.at(k, self.action(-k), PRIO_ARB - k)
        for end in (0, 3, 10, 10, 40, 200, 10_000):
            self.s.run_until(end)
            self.log.append(("end", end, self.s.now_us, self.s.limit_us))
        return self.log


@pytest.mark.parametrize("seed", range(40))
def test_c_and_python_run_the_same_events(seed: int) -> None:
    c_type = c_scheduler_type()
    ref = Program(Scheduler(), seed).run()
    got = Program(c_type(), seed).run()
    assert len(ref) > 100  # the program did something
    assert {e[0] for e in ref} >= {"run", "after", "due", "end", "timer"}
    assert got == ref


def test_errors_are_the_references() -> None:
    for sched in (Scheduler(), c_scheduler_type()()):
        sched.run_until(10)
        with pytest.raises(ValueError, match=r"^event in the past: 9 < 10 us$"):
            sched.at(9, print)
        with pytest.raises(ValueError, match=r"^event in the past: 9 < 10 us$"):
            sched.at_reserved(9, print, 2, sched.reserve())
        sched.after_instant(print)
        with pytest.raises(RuntimeError, match="already pending"):
            sched.after_instant(print)


def test_an_action_that_raises_leaves_both_alike() -> None:
    states = []
    for sched in (Scheduler(), c_scheduler_type()()):
        seen: list[int] = []

        def boom(t: int) -> None:
            raise ZeroDivisionError(t)

        sched.at(5, seen.append)
        sched.at(7, boom)
        sched.at(9, seen.append)
        with pytest.raises(ZeroDivisionError):
            sched.run_until(20)
        states.append((sched.now_us, sched.limit_us, list(seen)))
        sched.run_until(20)  # goes on with what is left
        states.append((sched.now_us, sched.limit_us, list(seen)))
    assert states[0] == states[2] == (7, -1, [5])
    assert states[1] == states[3] == (20, -1, [5, 9])


def test_c_refuses_what_is_not_an_int64() -> None:
    sched = c_scheduler_type()()
    ran: list[int] = []
    with pytest.raises(TypeError):
        sched.at(1.5, ran.append)  # the reference's heap would take a float time; the bench's are ints
    with pytest.raises(OverflowError):
        sched.at(2**63, ran.append)
    with pytest.raises(TypeError):
        sched.at(1)
    with pytest.raises(TypeError):
        sched.at_reserved(2, ran.append, 2.0, sched.reserve())
    sched.at(3, ran.append)
    sched.run_until(2**62)
    assert ran == [3]  # the refused calls queued nothing


def test_a_cycle_through_the_c_scheduler_is_collected() -> None:
    class Node:
        def __init__(self, sched: Any) -> None:
            self.sched = sched
            sched.at(100, self.tick)
            sched.after_instant(self.tick)

        def tick(self, t: int) -> None:
            pass

    node = Node(c_scheduler_type()())
    ref = weakref.ref(node)
    del node
    gc.collect()
    assert ref() is None


def test_new_scheduler_follows_aseha_sched(monkeypatch: pytest.MonkeyPatch) -> None:
    c_type = c_scheduler_type()
    monkeypatch.delenv("ASEHA_SCHED", raising=False)
    assert type(vtime.new_scheduler()) is c_type
    monkeypatch.setenv("ASEHA_SCHED", "py")
    assert type(vtime.new_scheduler()) is Scheduler
    monkeypatch.setenv("ASEHA_SCHED", "fast")
    with pytest.raises(csched.SchedulerBuildError, match=r"^ASEHA_SCHED must be one of auto, c, py, not 'fast'$"):
        vtime.new_scheduler()


def test_a_source_that_does_not_compile_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    c_scheduler_type()  # a compiler and Python's headers are there
    bad = tmp_path / "csched.c"
    bad.write_text("#include <Python.h>\nint broken(void) { return undeclared; }\n")
    with pytest.raises(csched.SchedulerBuildError) as err:
        csched.build(bad, tmp_path / "build")
    msg = str(err.value)
    assert msg.startswith("compiling csched.c failed: ") and "undeclared" in msg and "\n" not in msg
    assert not any((tmp_path / "build").rglob("*.so"))  # nothing half-built is cached
    # auto falls back to the Python scheduler; c insists
    monkeypatch.setattr(csched, "SOURCE", bad)
    monkeypatch.setattr(csched, "BUILD_DIR", tmp_path / "build")
    monkeypatch.setenv("ASEHA_SCHED", "auto")
    assert type(vtime.new_scheduler()) is Scheduler
    monkeypatch.setenv("ASEHA_SCHED", "c")
    with pytest.raises(csched.SchedulerBuildError, match="undeclared"):
        vtime.new_scheduler()


_SANITIZED_RUN = r"""
import gc, sys
sys.path.insert(0, sys.argv[2])
from pathlib import Path
from test_csched import Program
from ecu_emulator.canbus import csched
from ecu_emulator.canbus.vtime import Scheduler
mod = csched.load_module(Path(sys.argv[1]))
csched._loaded[Path(sys.argv[1])] = mod  # CanMedium takes this build's MediumCore
differ = sum(Program(mod.Scheduler(), s).run() != Program(Scheduler(), s).run() for s in range(30))
from test_medium_core import CASES, traffic
for k, (nodes, timing, extras) in enumerate(CASES):
    ch = f"san-{k}"
    got = traffic(mod.Scheduler(), k, nodes, timing, extras, ch + "c")
    differ += got != traffic(Scheduler(), k, nodes, timing, extras, ch + "p")
s = mod.Scheduler()
for k in range(300):  # the heap grows past its first 64 events, then empties
    s.at(k % 17, lambda t: None, k % 4)
s.at(5, lambda t: 1 / 0)
try:
    s.run_until(100)
except ZeroDivisionError:
    pass
s.run_until(100)
del s
gc.collect()
print("differ", differ)
"""


def test_c_scheduler_under_sanitizers(tmp_path: Path) -> None:
    """The same programs, the heap's growth, an action's exception and the medium core's traffic
    (tests/test_medium_core.py) with the module built with AddressSanitizer and
    UndefinedBehaviorSanitizer (any finding aborts the run)."""
    c_scheduler_type()
    gcc = c_compiler("gcc")
    libs = []
    for lib in ("libasan.so", "libubsan.so"):
        found = subprocess.run([gcc, f"-print-file-name={lib}"], capture_output=True, text=True).stdout.strip()
        if not Path(found).is_file():
            missing(f"{gcc} has no {lib}")
        libs.append(found)
    include = sysconfig.get_paths()["include"]
    so = tmp_path / f"{csched.MODULE}{sysconfig.get_config_var('EXT_SUFFIX')}"
    flags = [f for f in csched.CFLAGS if f != "-O2"]
    san = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-fno-omit-frame-pointer"]
    subprocess.run([gcc, *flags, *san, f"-I{include}", str(csched.SOURCE), "-o", str(so)], check=True)
    env = {**os.environ, "LD_PRELOAD": ":".join(libs), "ASAN_OPTIONS": "detect_leaks=0", "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-c", _SANITIZED_RUN, str(so), str(ROOT / "tests")],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["differ", "0"]


def test_a_bad_aseha_sched_is_one_line_from_the_cli(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from ecu_emulator.cli import main

    monkeypatch.setenv("ASEHA_SCHED", "fast")
    rc = main(["run", "--duration", "0.05", "--backend", "mil"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and "ASEHA_SCHED" in err[0], err
