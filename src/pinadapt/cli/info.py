"""``pinadapt info``: a robot's dynamics at its reference posture, its unknown parameters and what
the defaults assume of it."""

from __future__ import annotations

import argparse

import numpy as np

from pinadapt.cli import options
from pinadapt.control.preset import PAPER
from pinadapt.identify.logs import joint_angles
from pinadapt.model.loading import load_robot
from pinadapt.model.parameters import Parameters


def add(sub) -> None:
    p = sub.add_parser(
        "info",
        help="print a robot's dynamics and its unknown parameters",
        description="Print a robot's joints, limits and masses, and the unknown parameters a "
        "controller would adapt (their names, nominal values and bounds).",
    )
    p.add_argument(
        "--robot",
        default="two-link",
        help="URDF path or robot name (pinadapt robots); default %(default)s",
    )
    options.add_unknown(p)
    p.add_argument("--friction", action="store_true", help="add viscous and Coulomb unknowns")
    p.add_argument("--lock", nargs="*", metavar="JOINT", help="joints to lock")
    options.add_armature(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot, lock_joints=args.lock or (), armature=options.armature(args))
    unknown = options.unknown(args)
    params = Parameters(robot, unknown, friction=args.friction)
    q = robot.q_reference
    print(f"robot {robot.name!r}: nq = {robot.nq}, nv = {robot.nv}, bodies = {robot.nb}")
    print(f"  URDF        {robot.urdf_path}")
    print(f"  joints      {', '.join(robot.joint_names)}")
    print(f"  bodies      {', '.join(robot.body_names)} (end body: {robot.end_body})")
    print(f"  effort lim  {_per_joint(robot, robot.effort_limit, 'N·m', 'N')}")
    print(f"  known arm   {robot.arm or 'no (the generic defaults)'}")
    _print_assumptions(robot)
    angles = joint_angles(q[None, :], [robot.model.joints[j].nq for j in _joints(robot)])[0]
    print(f"\nat the reference configuration ({_per_joint(robot, angles, 'rad', 'm')}):")
    print(f"D(q) =\n{options.fmt(robot.D(q))}")
    print(f"G(q) = {options.fmt(robot.G(q))}")
    print(f"potential energy = {robot.potential_energy(q):.4f} J")
    truth = None
    if PAPER.applies(params) and not robot.payloads:
        truth = params.theta(robot.with_payload(PAPER.payload()))
    print(f"\nunknown parameters ({params.kind}, p = {params.p}):")
    header = f"  {'name':32s} {'nominal':>12s}" + (
        f" {'with payload':>14s}" if truth is not None else ""
    )
    print(header)
    theta = params.theta()
    for k, name in enumerate(params.names):
        row = f"  {name:32s} {theta[k]:12.6g}"
        if truth is not None:
            row += f" {truth[k]:14.6g}"
        print(row)
    return 0


def _joints(robot) -> range:
    return range(1, robot.model.njoints)


def _per_joint(robot, values, rotary: str, linear: str) -> str:
    """One value per joint with its unit: ``rotary`` for a revolute or continuous joint,
    ``linear`` for a prismatic one."""
    out = []
    for j, v in zip(_joints(robot), values, strict=True):
        prismatic = robot.model.joints[j].shortname().startswith("JointModelP")
        unit = linear if prismatic and "Planar" not in robot.model.joints[j].shortname() else rotary
        out.append(f"{robot.model.names[j]} {v:.4g} {unit}")
    return ", ".join(out)


def _print_assumptions(robot) -> None:
    """What the defaults assume of this arm: the payload allowance and where it comes from, the
    drives' rotor inertia, the joints whose default feedback the sampled-data cap cuts."""
    from pinadapt.control.defaults import allowance_assumption, capped_joints, payload_allowance

    M = payload_allowance(robot)
    said = allowance_assumption(robot)
    if said is not None:
        print(f"  payload     {M:.4g} kg assumed: {said}")
    else:
        print(f"  payload     {M:.4g} kg (the rated payload of {robot.arm}, RATED_PAYLOAD)")
    arm = np.asarray(robot.model.armature, dtype=float)
    if np.any(arm):
        print(f"  armature    {options.fmt(arm)} kg m^2")
    else:
        print(
            "  armature    none in the URDF: a real drive adds its rotor's reflected inertia "
            "(--armature)"
        )
    cut = capped_joints(robot)
    if cut:
        print(
            "  feedback    the sampled-data cap (dt = 2 ms) cuts "
            + ", ".join(f"{j} to K = {k:.4g} (of {t:.4g})" for j, t, k in cut)
        )
