#!/usr/bin/env python3
"""The twin's physics beside MuJoCo's, on the same URDF (issue 19's peer).

Steps urdf/needle_guide.urdf in MuJoCo (pip install mujoco; its native
`rollout` loop, no Python per step): every body kept (fusestatic off), three
position actuators on the joints, the twin's default step (2 ms; --dt-ms
sets another), gravity as the default scenario has it in the robot frame.
Prints microseconds per step for the robot at rest and for a gland-centre
insertion of the twin's simulated length (8.144 s: retract, align, insert,
settle, the setpoints ramped at the URDF's joint velocities), and how far
the joints end from their setpoints.

Run: python3 benches/mujoco_peer.py [--dt-ms 2]
(compare: cargo bench --bench hot_paths -- physics)
"""
import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout

URDF = "urdf/needle_guide.urdf"
DT = 2e-3  # set from --dt-ms in main()
# The default scenario's gravity in the robot frame, m/s^2: g_mri carried by
# the true registration (README, Conventions).
GRAVITY = [-9.476, 0.0, -2.539]
# The gland centre's setpoints (translation m, rotation rad, insertion m):
# the course notes' IK of (50, 0, 64.142) mm.
TARGET = np.array([0.014142, 0.0, 0.070711])
VELOCITY = np.array([0.020, np.radians(30.0), 0.020])  # the URDF's limits
# The twin's insertion of the gland centre, simulated seconds (`needle-twin
# simulate --target 50,0,64.142 --json`, summary.simulated_s).
INSERTION_S = 8.144
STEPS = 4072  # INSERTION_S / DT, set in main()


def model():
    spec = mujoco.MjSpec.from_file(URDF)
    spec.compiler.fusestatic = False
    spec.option.timestep = DT
    spec.option.gravity = GRAVITY
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    m = spec.compile()
    # Stiff position servos (the twin's drive is 1e6 1/s^2 per unit mass),
    # critically damped on each joint's own mass or inertia.
    spec = mujoco.MjSpec.from_file(URDF)
    spec.compiler.fusestatic = False
    spec.option.timestep = DT
    spec.option.gravity = GRAVITY
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    inertia = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, inertia)
    for k, j in enumerate(["translation", "rotation", "insertion"]):
        dof = m.joint(j).dofadr[0]
        mass = inertia[dof, dof]
        kp = 1e6 * mass
        a = spec.add_actuator()
        a.name = j
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.target = j
        a.set_to_position(kp=kp, kv=2.0 * np.sqrt(kp * mass))
    return spec.compile()


def trajectory(home):
    """Setpoints per step: retract (already), align translation and
    rotation at their velocities, insert, then hold to the end."""
    out = np.tile(home, (STEPS, 1))
    q = home.copy()
    for i in range(STEPS):
        for k in (0, 1):
            step = VELOCITY[k] * DT
            q[k] += np.clip(TARGET[k] - q[k], -step, step)
        if np.allclose(q[:2], TARGET[:2]):
            step = VELOCITY[2] * DT
            q[2] += np.clip(TARGET[2] - q[2], -step, step)
        out[i] = q
    return out


def timed(m, d, state, ctrl, repeats=5):
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        st, _ = rollout.rollout(m, d, state, ctrl[None], nstep=len(ctrl))
        best = min(best, time.perf_counter() - t)
    return best, st


def main():
    global DT, STEPS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt-ms", type=float, default=2.0, help="time step, ms (the twin's default: 2)")
    DT = parser.parse_args().dt_ms / 1e3
    STEPS = round(INSERTION_S / DT)
    m = model()
    d = mujoco.MjData(m)
    home = np.array([0.015, 0.0, 0.0])
    d.qpos[:] = home
    mujoco.mj_forward(m, d)
    size = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state = np.zeros((1, size))
    mujoco.mj_getState(m, d, state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rest = np.tile(home, (100_000, 1))
    t, _ = timed(m, d, state, rest)
    print(f"mujoco {mujoco.__version__}: {m.nbody} bodies, {m.nu} position actuators, dt {DT * 1e3:g} ms")
    print(f"step (robot holding still): {t / len(rest) * 1e6:.3f} us")
    ctrl = trajectory(home)
    t, st = timed(m, d, state, ctrl)
    qpos = st[0, -1, 1 : 1 + m.nq]
    err = np.abs(qpos - TARGET) * np.array([1e3, np.degrees(1.0), 1e3])
    print(f"insertion of the gland centre ({STEPS} steps): {t * 1e3:.2f} ms, {t / STEPS * 1e6:.3f} us/step")
    print(f"joints at the end minus setpoints: {err[0]:.4f} mm, {err[1]:.4f} deg, {err[2]:.4f} mm")


if __name__ == "__main__":
    main()
