import pytest

from anima.cli import main
from anima.datasets.fetch import check
from anima.datasets.registry import DATASETS, dataset_for_path, get_dataset, read_manifest
from anima.errors import MalformedFileError
from anima.paths import require_data


def test_every_dataset_has_facts_and_a_manifest_with_sources():
    assert {"eth_ucy", "humaneva_i", "cmu_rfc", "cmu_bvh_iclone", "deepmimic", "amp_isaacgymenvs"} <= set(DATASETS)
    for d in DATASETS.values():
        assert d.license and d.citation and d.origin and d.entries, d.name
        assert d.fetchable != bool(d.registration), d.name
    eth = {e.path: e for e in get_dataset("eth_ucy").entries}
    assert eth["eth/test/biwi_eth.txt"].source_path == "experiments/pedestrians/raw/eth/test/biwi_eth.txt"
    assert eth["PROVENANCE.md"].source == ""  # the curator's file is not fetched
    bvh = {e.path: e for e in get_dataset("cmu_bvh_iclone").entries}
    assert bvh["cmu_index.csv"].source_path == "CMU data.csv"


def test_dataset_for_path_and_unknown_name():
    assert dataset_for_path(("pose3d", "humaneva_i", "data_3d_humaneva15.npz")).name == "humaneva_i"
    assert dataset_for_path(("eth_ucy", "eth", "train")).name == "eth_ucy"
    assert dataset_for_path(("nothing",)) is None
    with pytest.raises(FileNotFoundError, match="anima data list"):
        get_dataset("h36m")


def test_no_data_error_names_the_dataset_and_the_command(monkeypatch, tmp_path):
    monkeypatch.setenv("ANIMA_DATA", str(tmp_path / "absent"))
    with pytest.raises(FileNotFoundError, match=r"humaneva_i dataset .*`anima data fetch humaneva_i`"):
        require_data("pose3d", "humaneva_i", "data_3d_humaneva15.npz")
    monkeypatch.setenv("ANIMA_DATA", str(tmp_path))
    with pytest.raises(FileNotFoundError, match=r"eth_ucy dataset .* missing .*`anima data fetch eth_ucy`"):
        require_data("eth_ucy", "eth", "train")


def test_bad_manifest_line_names_file_and_line(tmp_path):
    bad = tmp_path / "x.tsv"
    bad.write_text("# header\na\t1\tabc\t\t\nb\tten\tabc\t\t\n")
    with pytest.raises(MalformedFileError, match=r"x.tsv:3: bad size"):
        read_manifest(bad)


def test_shared_data_is_complete_by_its_manifests(data_dir):
    for name in ("eth_ucy", "cmu_rfc", "deepmimic"):
        d = get_dataset(name)
        assert check(d, data_dir.joinpath(*d.folder)).complete, name


def test_data_list_cli_reports_status_license_and_command(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("ANIMA_DATA", str(tmp_path))
    (tmp_path / "mocap" / "cmu_heiden").mkdir(parents=True)
    assert main(["data", "list", "--quick"]) == 0
    out = capsys.readouterr().out
    assert f"data root: {tmp_path}" in out
    heiden = out.split("cmu_heiden:")[1].split("\n\n")[0]
    assert "incomplete: 0/2 files" in heiden and "free for all uses" in heiden
    assert "anima data fetch cmu_heiden" in heiden
    assert "status:   absent" in out.split("eth_ucy:")[1].split("\n\n")[0]
