"""`occmap.compare` is `occmap compare --json` (and `--exact --json` with
exact=True): the same dict, by class, with the confusion matrix."""

import json

import pytest
from conftest import INTEL

import occmap


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    d = tmp_path_factory.mktemp("compare")
    a = occmap.map_files(INTEL, occmap.MapConfig(resolution=0.2))
    b = occmap.map_files(INTEL, occmap.MapConfig(resolution=0.2, max_range=10.0))
    a.save(d / "a.occ")
    b.save(d / "b.occ")
    a.save(d / "a.bt")
    return d, a, b


def test_the_dict_is_the_clis(maps, cli):
    d, a, b = maps
    la, lb = occmap.load(d / "a.occ"), occmap.load(d / "b.occ")
    for exact, flags in ((False, []), (True, ["--exact"])):
        got = occmap.compare(la, lb, exact=exact)
        p = cli("compare", d / "a.occ", d / "b.occ", "--json", *flags, check=False)
        assert got == json.loads(p.stdout)
        # The maps in memory: the same counts (examples are the first
        # differences in the maps' own cell order).
        mem = occmap.compare(a, b, exact=exact)
        mem.pop("examples"), got.pop("examples")
        if exact:
            mem["exact_cells"].pop("examples"), got["exact_cells"].pop("examples")
        assert mem == got
    got = occmap.compare(a, b)
    assert set(got["confusion"]) == {"occupied", "free", "unknown"}
    assert got["agree"] == got["confusion"]["occupied"]["occupied"] + got["confusion"]["free"]["free"]
    assert not got["exact"] and 0.0 < got["agreement"] < 1.0
    assert "exact_cells" not in got and "exact_cells" in occmap.compare(a, b, exact=True)


def test_a_bt_round_trip_agrees_by_class(maps, cli):
    d, a, _ = maps
    bt = occmap.load(d / "a.bt")
    got = occmap.compare(occmap.load(d / "a.occ"), bt)
    assert got["agreement"] == 1.0
    assert got == json.loads(cli("compare", d / "a.occ", d / "a.bt", "--json").stdout)


def test_different_resolutions_raise(maps):
    _, a, _ = maps
    fine = occmap.map_files(INTEL, occmap.MapConfig(resolution=0.1))
    with pytest.raises(ValueError, match="different resolutions"):
        occmap.compare(a, fine)
