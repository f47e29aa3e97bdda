"""The dataset registry: facts from each data folder's PROVENANCE.md, and a manifest of its files.

A manifest (``manifests/NAME.tsv``, written by ``python -m anima.datasets.manifest DATA_ROOT``) has one row
per file: path inside the dataset folder, size, sha256, and where the file comes from in its public source
(``owner/repo@commit`` and the path there; empty for files the data's curator wrote, such as PROVENANCE.md).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

from anima.errors import MalformedFileError

MANIFESTS = Path(__file__).resolve().parent / "manifests"
CMU_LICENSE = "CMU mocap: free for all uses; do not resell directly, even converted"
CMU_CITATION = "CMU Graphics Lab Motion Capture Database, mocap.cs.cmu.edu (NSF EIA-0196217)"


@dataclass(frozen=True)
class Entry:
    """One file of a dataset and where it comes from."""

    path: str  # inside the dataset folder, '/'-separated
    size: int
    sha256: str
    source: str = ""  # "owner/repo@commit", empty when only the curator has it
    source_path: str = ""


@dataclass(frozen=True)
class Dataset:
    name: str
    title: str
    folder: tuple[str, ...]  # inside the data root
    license: str
    citation: str
    origin: str  # where it comes from, for people
    used_by: str
    registration: tuple[str, ...] = ()  # steps to get it, when its terms need a registration
    entries: tuple[Entry, ...] = field(default=(), repr=False)

    @property
    def fetchable(self) -> bool:
        return not self.registration and any(e.source for e in self.entries)

    def relative(self) -> str:
        return "/".join(self.folder)


def read_manifest(path: Path) -> tuple[Entry, ...]:
    """The entries of a manifest file (tab-separated: path, size, sha256, source, source path)."""
    entries = []
    with open(path, newline="", encoding="utf-8") as f:
        for line_no, row in enumerate(csv.reader(f, delimiter="\t"), start=1):
            if not row or row[0].startswith("#"):
                continue
            if len(row) != 5:
                raise MalformedFileError(path, f"expected 5 tab-separated fields, got {len(row)}", line_no)
            try:
                entries.append(Entry(row[0], int(row[1]), row[2], row[3], row[4]))
            except ValueError as exc:
                raise MalformedFileError(path, f"bad size {row[1]!r}", line_no) from exc
    return tuple(entries)


def write_manifest(path: Path, entries: list[Entry]) -> None:
    from anima.atomic import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        f.write("# path\tsize\tsha256\tsource\tsource_path\n")
        writer = csv.writer(f, delimiter="\t", lineterminator="\n")
        for e in sorted(entries, key=lambda e: e.path):
            writer.writerow([e.path, e.size, e.sha256, e.source, e.source_path])


def _dataset(name: str, **facts) -> Dataset:
    manifest = MANIFESTS / f"{name}.tsv"
    return Dataset(name=name, entries=read_manifest(manifest) if manifest.is_file() else (), **facts)


HUMANEVA_STEPS = (
    "Register for HumanEva-I at http://humaneva.is.tue.mpg.de (Brown University; research use only).",
    "Download the HumanEva-I data and the critical-fix update; unpack them into one folder.",
    "Make the 15-joint npz files with VideoPose3D's preparation script (github.com/facebookresearch/"
    "VideoPose3D, data/prepare_data_humaneva.py): data_3d_humaneva15.npz and data_2d_humaneva15_gt.npz.",
    "Put both files in DATA_ROOT/pose3d/humaneva_i/ and run `anima data list` to check them.",
)

DATASETS: dict[str, Dataset] = {d.name: d for d in (
    _dataset("eth_ucy", title="ETH/UCY pedestrian trajectories (leave-one-scene-out splits)", folder=("eth_ucy",),
             license="research use (BIWI ETH Zurich, University of Cyprus); no license stated by the copy",
             citation="Pellegrini et al., ICCV 2009 (ETH); Lerner et al., Eurographics 2007 (UCY)",
             origin="github.com/StanfordASL/Trajectron-plus-plus experiments/pedestrians/raw",
             used_by="anima traj"),
    _dataset("humaneva_i", title="HumanEva-I 3D joints + ground-truth 2D (VideoPose3D humaneva15)",
             folder=("pose3d", "humaneva_i"),
             license="research use only, behind a registration; redistribution not allowed as far as known",
             citation="Sigal, Balan & Black, HumanEva, IJCV 2010",
             origin="humaneva.is.tue.mpg.de (registration), preprocessed with VideoPose3D",
             used_by="anima forecast --dataset humaneva", registration=HUMANEVA_STEPS),
    _dataset("cmu_rfc", title="CMU agile clips (ballet, backflip, cartwheel, flips, kick) + skeletons 01, 08",
             folder=("mocap", "cmu_rfc"), license=CMU_LICENSE, citation=CMU_CITATION,
             origin="github.com/Khrylx/RFC data/cmu_mocap", used_by="anima imitate CLIP"),
    _dataset("cmu_gsimchoni", title="CMU dance/acrobatic clips, each with its own skeleton",
             folder=("mocap", "cmu_gsimchoni"), license=CMU_LICENSE, citation=CMU_CITATION,
             origin="github.com/gsimchoni/mocap inst/extdata", used_by="anima replay / imitate CLIP"),
    _dataset("cmu_heiden", title="CMU walk 02_01 + subject-12 skeleton", folder=("mocap", "cmu_heiden"),
             license=CMU_LICENSE, citation=CMU_CITATION,
             origin="github.com/eric-heiden/mocap-roboschool-demo examples", used_by="tests, anima replay"),
    _dataset("cmu_bvh_iclone", title="61 CMU clips of subjects 01-07 as BVH on the iClone rig, 60 fps",
             folder=("mocap", "cmu_bvh_iclone"), license=CMU_LICENSE, citation=CMU_CITATION,
             origin="github.com/DragonForgedTheArtist/IClone-CMU-Mocap All_BVH",
             used_by="anima forecast --dataset cmu"),
    _dataset("cmu_amc_large", title="185 native CMU ASF/AMC clips of 20 subjects, train/test split",
             folder=("mocap", "cmu_amc_large"), license=CMU_LICENSE, citation=CMU_CITATION,
             origin="five public GitHub copies of CMU files (manifest.csv names each file's source)",
             used_by="motion datasets (generalisation to unseen subjects)"),
    _dataset("deepmimic", title="DeepMimic humanoid3d reference motions (20 clips) + character",
             folder=("mocap", "deepmimic"), license="MIT (DeepMimic repo); CMU terms for CMU-derived clips",
             citation="Peng et al., DeepMimic, SIGGRAPH 2018", origin="github.com/xbpeng/DeepMimic data/",
             used_by="anima replay / imitate CLIP"),
    _dataset("amp_isaacgymenvs", title="AMP humanoid clips (6), their CMU source FBX and T-poses",
             folder=("mocap", "amp_isaacgymenvs"), license="BSD-3 (IsaacGymEnvs); CMU terms for the motions",
             citation="Peng et al., AMP, SIGGRAPH 2021; CMU mocap",
             origin="github.com/NVIDIA-Omniverse/IsaacGymEnvs assets/amp", used_by="motion readers"),
)}


def get_dataset(name: str) -> Dataset:
    try:
        return DATASETS[name]
    except KeyError:
        raise FileNotFoundError(f"no dataset {name!r}: `anima data list` shows {', '.join(DATASETS)}") from None


def dataset_for_path(parts: tuple[str, ...]) -> Dataset | None:
    """The dataset whose folder holds the data-root-relative path ``parts``."""
    for dataset in DATASETS.values():
        if tuple(parts[:len(dataset.folder)]) == dataset.folder:
            return dataset
    return None
