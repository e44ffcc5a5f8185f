"""The bounds an answer sits on, each named with the vehicle file's key and a ``--set`` that widens it."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np

from robur_opt.models.vehicle import load_vehicle_config
from robur_opt.models.wingbeat import GENE_NAMES, default_genes
from robur_opt.ocp.answer_bounds import answer_bounds

CONFIG = load_vehicle_config()


def _answer(area: float, aspect_ratio: float, frequency: float, dihedral_peak: float, free_morphology: bool = True,
            genes=None) -> SimpleNamespace:
    """What :func:`answer_bounds` reads of a solution: its wing, frequency, joint series and settings."""
    t = np.linspace(0.0, 1.0, 101)
    q = np.zeros((t.size, 4))
    q[:, 0] = dihedral_peak * np.sin(2 * np.pi * t)
    q[:, 2] = 0.3 * (1 - np.cos(2 * np.pi * t)) / 2   # folding from 0 (unfolded): never a bound to report
    return SimpleNamespace(mode=SimpleNamespace(config=CONFIG, settings=SimpleNamespace(free_morphology=free_morphology)),
                           morphology=np.array([area, aspect_ratio]), frequency_hz=frequency, dense={"q": q},
                           sinusoid_genes=genes)


def _widened(sentence: str) -> tuple[str, list[float]]:
    """The ``--set KEY=[low,high]`` of a sentence, applied to the vehicle file: the key and its new range."""
    key, value = re.search(r"--set (\S+)=(\[\S+\])", sentence).groups()
    section, name = key.split(".")
    return key, [float(v) for v in load_vehicle_config(None, {key: value})[section][name]]


def test_an_answer_on_its_bounds_gets_a_sentence_each_whose_set_widens_that_bound():
    low_area, high_ar = CONFIG["genome"]["wing_area_m2"][0], CONFIG["genome"]["aspect_ratio"][1]
    dihedral_high = CONFIG["ocp"]["dihedral_range_rad"][1]
    sentences = answer_bounds(_answer(low_area * (1 + 1e-5), high_ar * (1 - 1e-5), 2.0, dihedral_high))
    assert [s.split(" at its ")[0] for s in sentences] == ["wing area", "aspect ratio", "dihedral range",
                                                           "dihedral range"]
    assert "upper bound 60 deg" in sentences[3] and "lower bound -60 deg" in sentences[2]
    for sentence, bound in zip(sentences, (("genome", "wing_area_m2", 0), ("genome", "aspect_ratio", 1),
                                            ("ocp", "dihedral_range_rad", 0), ("ocp", "dihedral_range_rad", 1))):
        key, widened = _widened(sentence)
        section, name, side = bound
        assert key == f"{section}.{name}"
        old = CONFIG[section][name]
        assert widened[1 - side] == old[1 - side]   # the other bound kept
        assert (widened[side] < old[side]) if side == 0 else (widened[side] > old[side])
        assert widened[0] > 0 or section == "ocp"   # a wing's area stays positive


def test_an_answer_inside_its_bounds_or_with_a_fixed_wing_gets_none():
    area = float(np.mean(CONFIG["genome"]["wing_area_m2"]))
    assert answer_bounds(_answer(area, 7.0, 2.0, 0.5)) == []
    # the wing not free: its area at a genome bound is the user's choice, not the optimum's
    assert answer_bounds(_answer(CONFIG["genome"]["wing_area_m2"][0], 7.0, 2.0, 0.5, free_morphology=False)) == []
    low_f = CONFIG["ocp"]["frequency_range_Hz"][0]
    assert [s.split(" at its ")[0] for s in answer_bounds(_answer(area, 7.0, low_f, 0.5))] == ["flapping frequency"]


def test_a_sinusoid_at_its_amplitude_bound_is_named_by_its_gene():
    genes = default_genes(CONFIG).copy()
    genes[GENE_NAMES.index("dihedral_amplitude_rad")] = CONFIG["genome"]["dihedral_amplitude_rad"][1]
    sentences = answer_bounds(_answer(float(np.mean(CONFIG["genome"]["wing_area_m2"])), 7.0, 2.0, 0.5, genes=genes))
    assert len(sentences) == 1 and sentences[0].startswith("dihedral amplitude at its upper bound 60 deg")
    assert _widened(sentences[0])[0] == "genome.dihedral_amplitude_rad"
