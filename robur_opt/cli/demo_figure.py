"""``demo.png``: one panel per stage of ``robur-opt demo`` (the GA's archive, the polished sinusoid, the OCP,
the mechanism, the powers over the beat, the motor set-points), angles in degrees on the axes, the title
inside the figure."""

from __future__ import annotations

from typing import Any

import numpy as np

JOINTS = ("dihedral", "shoulder incidence", "wrist sweep", "wrist incidence")


def _joint_panel(axis: Any, solution: Any, title: str, reference: Any = None, reference_label: str = "") -> None:
    """The four joint angles [deg] of ``solution`` over its phase, ``reference``'s dashed in the same colours."""
    phase = solution.dense["t"] / solution.period_s
    for k, name in enumerate(JOINTS):
        line, = axis.plot(phase, np.degrees(solution.dense["q"][:, k]), label=name)
        if reference is not None:
            axis.plot(reference.dense["t"] / reference.period_s, np.degrees(reference.dense["q"][:, k]), "--",
                      color=line.get_color(), lw=0.8, label=f"{name} ({reference_label})" if k == 0 else None)
    axis.set_title(title, fontsize=10)
    axis.set_xlabel("phase t / T")
    axis.set_ylabel("joint angle [deg]")
    axis.legend(fontsize=7)


def demo_figure(plt: Any, speed: float, ga: Any, ga_seed: Any, sinusoid: tuple, ocp: tuple, mechanism: tuple,
                setpoints: dict[str, np.ndarray]) -> Any:
    """The demo's figure (a matplotlib Figure, 2 x 3 panels) from each stage's answer: ``ga`` the GA's result,
    ``ga_seed`` the member it handed on, ``sinusoid``, ``ocp`` and ``mechanism`` (solution, record) pairs and
    ``setpoints`` the export's columns."""
    (polished, polished_record), (solution, record), (drive, drive_record) = sinusoid, ocp, mechanism
    figure, axes = plt.subplots(2, 3, figsize=(16, 8.5))
    panel = axes[0, 0]
    panel.scatter(ga.records["rec_F"][:, 0], ga.records["rec_F"][:, 1], s=5, c="0.7", label="GA: flights evaluated")
    panel.plot(ga.archive_F[:, 0], ga.archive_F[:, 1], "o-", color="C3", ms=3, label="GA archive")
    panel.axhline(ga_seed.specific_power_W_per_kg, color="C3", ls=":", label="GA member handed on")
    for stage, value, colour in (("polished sinusoid", polished_record, "C1"), ("OCP", record, "C0"),
                                 ("mechanism (electrical)", drive_record, "C2")):
        panel.axhline(value["specific_power_W_per_kg"], color=colour, label=f"{stage} (periodic, level)")
    panel.set_yscale("log")
    panel.set_xlim(0, max(5.0, float(np.max(ga.archive_F[:, 0])) * 1.1))
    panel.set_title("1 GA: open-loop ten-second flights", fontsize=10)
    panel.set_xlabel("horizontality [m]")
    panel.set_ylabel("specific power [W/kg] (log)")
    panel.legend(fontsize=7)
    _joint_panel(axes[0, 1], polished, f"2 polished sinusoid: {polished_record['specific_power_W_per_kg']:.1f} W/kg")
    _joint_panel(axes[0, 2], solution, f"3 OCP, joints and wing free: {record['specific_power_W_per_kg']:.1f} W/kg",
                 polished, "sinusoid, dashed")
    _joint_panel(axes[1, 0], drive, f"4 mechanism: {drive_record['specific_power_W_per_kg']:.1f} W/kg electrical",
                 solution, "OCP, dashed")
    panel = axes[1, 1]
    for label, answer in (("polished sinusoid: sum |tau qdot|", polished), ("OCP: sum |tau qdot|", solution)):
        panel.plot(answer.dense["t"] / answer.period_s, answer.dense["power_abs_W"], label=label)
    electrical = np.sum(np.maximum(drive.dense["motor_electrical_W"], 0.0), axis=1)
    panel.plot(drive.dense["t"] / drive.period_s, electrical, label="mechanism: motors' electrical (no regeneration)")
    panel.set_title("the powers over the beat (both wings)", fontsize=10)
    panel.set_xlabel("phase t / T")
    panel.set_ylabel("power [W]")
    panel.legend(fontsize=7)
    panel = axes[1, 2]
    for k, name in ((1, "front"), (2, "front"), (3, "rear"), (4, "rear")):
        panel.plot(setpoints["t_s"] / drive.period_s, np.degrees(np.unwrap(setpoints[f"u{k}_rad"])),
                   label=f"motor u{k} ({name} mechanism)")
    panel.set_title("5 set-points: motor angles (motor_angles.csv, in rad)", fontsize=10)
    panel.set_xlabel("phase t / T")
    panel.set_ylabel("motor angle [deg]")
    panel.legend(fontsize=7)
    for axis in axes.ravel():
        axis.grid(True, alpha=0.3)
    ratios = ", ".join(f"{name} {d['gear_ratio']:.1f}:1" for name, d in drive_record["drive"].items())
    figure.suptitle(f"robur-opt demo at {speed:g} m/s: GA member {ga_seed.specific_power_W_per_kg:.0f} W/kg (open loop) "
                    f"-> polished sinusoid {polished_record['specific_power_W_per_kg']:.1f} -> OCP "
                    f"{record['specific_power_W_per_kg']:.1f} W/kg mechanical at {record['frequency_Hz']:.2f} Hz\n"
                    f"-> mechanism {drive_record['specific_power_W_per_kg']:.1f} W/kg electrical at "
                    f"{drive_record['frequency_Hz']:.2f} Hz, gear ratios {ratios} (verified, within the motor limits)",
                    fontsize=11)
    figure.tight_layout(rect=(0, 0, 1, 0.93))   # the two-line title stays inside the figure
    return figure
