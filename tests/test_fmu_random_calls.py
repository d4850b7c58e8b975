"""Random FMI 2.0 call sequences against our plant FMU: no crash, no hang.

Each sequence instantiates the FMU, makes random calls in random order with
random, often invalid, arguments (value references out of range, NaN and
huge values, n_substeps at the 32-bit limits, negative and huge steps,
tampered serialized states) and frees the instance. The sequences run in
forked children, so that a crash is seen as the child's exit status and a
hang as a child still alive at the join timeout. Seeded.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import random

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from raw_fmu import Unzipped, fmi2_callbacks

CHILDREN = 12
SEQUENCES_PER_CHILD = 25  # 300 sequences in all
CALLS_PER_SEQUENCE = 30
JOIN_TIMEOUT = 60.0  # [s] per child: one sequence takes milliseconds

_REALS = [0.0, 1.0, -1.0, 0.01, 1e-300, 1e300, -1e300, math.nan, math.inf, -math.inf, 0.5]
_INTS = [0, 1, 2, 10, 10000, 10001, -1, 2**31 - 1, -(2**31), 12345]


def _real(rng: random.Random) -> float:
    return rng.choice(_REALS) if rng.random() < 0.5 else rng.uniform(-2.0, 2.0)


def _vrs(rng: random.Random, n_vars: int) -> list[int]:
    return [rng.randrange(n_vars + 3) for _ in range(rng.randint(0, 4))]


def _sequence(fmu: FMU2Slave, callbacks: object, rng: random.Random, n_vars: int,
              vr_sub: int) -> None:
    fmu.instantiate(callbacks=callbacks, loggingOn=rng.random() < 0.5)
    states: list[object] = []
    t = 0.0
    # mostly the life cycle's order (set, setup, enter, exit, step ...), with random
    # calls in between and any call anywhere now and then
    backbone = [4, 3, 0, 4, 1, 3, 2, 7, 7, 8]
    for k in range(CALLS_PER_SEQUENCE):
        lifecycle = k < len(backbone) and rng.random() < 0.8
        op = backbone[k] if lifecycle else rng.choice([*range(14), 7, 8, 10])
        try:
            if op == 0:
                fmu.setupExperiment(tolerance=rng.choice([None, 1e-6]), startTime=_real(rng),
                                    stopTime=rng.choice([None, _real(rng), 1.0]))
            elif op == 1:
                fmu.enterInitializationMode()
            elif op == 2:
                fmu.exitInitializationMode()
            elif op == 3:
                vrs = _vrs(rng, n_vars)
                fmu.setReal(vrs, [_real(rng) for _ in vrs])
            elif op == 4:
                vrs = _vrs(rng, n_vars) + ([vr_sub] if rng.random() < 0.7 else [])
                fmu.setInteger(vrs, [rng.choice(_INTS) for _ in vrs])
            elif op == 5:
                fmu.getReal(_vrs(rng, n_vars))
            elif op == 6:
                fmu.getInteger(_vrs(rng, n_vars))
            elif op in (7, 8):
                dt = rng.choice([0.002, 0.01, -0.002, 0.0, 1e6, math.nan, 0.1])
                fmu.doStep(rng.choice([t, t, _real(rng)]), dt)
                if math.isfinite(dt) and dt > 0:
                    t += dt
            elif op == 9:
                fmu.terminate()
            elif op == 10:
                fmu.reset()
            elif op == 11:
                if states and rng.random() < 0.5:
                    fmu.setFMUstate(rng.choice(states))
                else:
                    states.append(fmu.getFMUstate())
            elif op == 12 and states:
                data = bytearray(fmu.serializeFMUstate(rng.choice(states)))
                for _ in range(rng.randint(0, 3)):  # tamper: header or values
                    data[rng.randrange(len(data))] = rng.randrange(256)
                if rng.random() < 0.2:
                    data = data[: rng.randrange(len(data))]
                states.append(fmu.deSerializeFMUstate(bytes(data)))
            elif op == 13:
                fmu.setDebugLogging(rng.random() < 0.5,
                                    rng.sample(["logStatusError", "logCalls", "nope"],
                                               rng.randint(0, 2)))
        except FMICallException:
            pass  # an error status is a fine answer; a crash or a hang is not
        except Exception as exc:  # fmpy refuses some arguments before the call
            if not isinstance(exc, (ValueError, TypeError, OverflowError)):
                raise
    for s in states:
        with contextlib.suppress(FMICallException):
            fmu.freeFMUstate(s)
    fmu.freeInstance()


def _child(folder: str, guid: str, ident: str, n_vars: int, vr_sub: int, seed: int) -> None:
    log: list[bytes] = []

    def logger(_env, _name, _status, _category, message) -> None:
        log.append(message)
        del log[:-50]

    callbacks = fmi2_callbacks(logger)
    for i in range(SEQUENCES_PER_CHILD):
        rng = random.Random(seed * 1000 + i)
        fmu = FMU2Slave(guid=guid, unzipDirectory=folder, modelIdentifier=ident,
                        instanceName=f"random{i}")
        _sequence(fmu, callbacks, rng, n_vars, vr_sub)  # frees the instance and the library
    os._exit(0)  # skip the parent's atexit handlers in the fork


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_random_fmi_call_sequences_neither_crash_nor_hang(unzipped: Unzipped) -> None:
    folder, md, vrs = unzipped
    n_vars = len(md.modelVariables)
    vr_sub = vrs["n_substeps"]  # _sequence aims op 4 at it
    ctx = multiprocessing.get_context("fork")
    bad = []
    for batch in range(0, CHILDREN, 2):  # two at a time on a shared machine
        procs = [ctx.Process(target=_child, args=(folder, md.guid,
                                                  md.coSimulation.modelIdentifier, n_vars, vr_sub,
                                                  s))
                 for s in range(batch, min(batch + 2, CHILDREN))]
        for p in procs:
            p.start()
        for seed, p in enumerate(procs, start=batch):
            p.join(JOIN_TIMEOUT)
            if p.is_alive():
                p.kill()
                p.join()
                bad.append(f"child {seed}: still running after {JOIN_TIMEOUT:g} s (hang)")
            elif p.exitcode != 0:
                bad.append(f"child {seed}: exit code {p.exitcode}")
    assert not bad, f"{len(bad)} of {CHILDREN} children failed: {bad}"
