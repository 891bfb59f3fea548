# Rule: the ontology is consistent for HermiT (Java), and HermiT does notice an
# inconsistency (a target that is also a vehicle), so the check can fail. Slow: ~2 s.
"""HermiT consistency check of the generated ontology."""

from __future__ import annotations

import pathlib
import shutil

import owlready2
import pytest

from wm_server.ontology import build

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("java") is None, reason="HermiT needs Java"),
]


def _reason(tmp_path: pathlib.Path, extra_individual: bool) -> None:
    path = tmp_path / "auvwm.nt"
    build.build_graph().serialize(path, format="nt", encoding="utf-8")
    world = owlready2.World()
    try:
        onto = world.get_ontology(path.as_uri()).load()
        if extra_individual:
            with onto:
                both = onto.Target("chimera")
                both.is_a.append(onto.Vehicle)
        with onto:
            owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
    finally:
        world.close()


def test_ontology_is_consistent(tmp_path: pathlib.Path) -> None:
    _reason(tmp_path, extra_individual=False)


def test_hermit_finds_a_target_that_is_a_vehicle(tmp_path: pathlib.Path) -> None:
    with pytest.raises(owlready2.OwlReadyInconsistentOntologyError):
        _reason(tmp_path, extra_individual=True)
