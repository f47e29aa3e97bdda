"""Write the manifests of every dataset from a data root that holds them: ``python -m anima.datasets.manifest
DATA_ROOT``. Each file's public source follows its folder's PROVENANCE.md (the rules below); a file no rule
covers (PROVENANCE.md, the curator's split lists) gets an empty source and is not fetched."""

from __future__ import annotations

import csv
import hashlib
import sys
from pathlib import Path

from anima.datasets.registry import DATASETS, MANIFESTS, Entry, write_manifest

# dataset -> (local prefix, "owner/repo@commit", prefix in the source), from each PROVENANCE.md
SOURCE_RULES: dict[str, tuple[tuple[str, str, str], ...]] = {
    "eth_ucy": (("", "StanfordASL/Trajectron-plus-plus@1031c7bd1a444273af378c1ec1dcca907ba59830",
                 "experiments/pedestrians/raw/"),),
    "cmu_rfc": (("asf/", "Khrylx/RFC@822430569cb5dad6e89db424a25bce3a3593a29d", "data/cmu_mocap/asf/"),
                ("amc/", "Khrylx/RFC@822430569cb5dad6e89db424a25bce3a3593a29d", "data/cmu_mocap/amc/")),
    "cmu_gsimchoni": (("", "gsimchoni/mocap@afc152978d894fa6c5be6f1216be09154155c05b", "inst/extdata/"),),
    "cmu_heiden": (("", "eric-heiden/mocap-roboschool-demo@17a950b76e7887322c865630c810c1be070749c8",
                    "examples/"),),
    "cmu_bvh_iclone": (
        ("subjects/", "DragonForgedTheArtist/IClone-CMU-Mocap@79529f962ade3274163af53cd92179cee2ed9407",
         "All_BVH/subjects/"),
        ("cmu_index.csv", "DragonForgedTheArtist/IClone-CMU-Mocap@79529f962ade3274163af53cd92179cee2ed9407",
         "CMU data.csv")),
    "deepmimic": (("motions/", "xbpeng/DeepMimic@1f915c52fcd4b95b5f5f15b759ae91bd81e9a801", "data/motions/"),
                  ("characters/", "xbpeng/DeepMimic@1f915c52fcd4b95b5f5f15b759ae91bd81e9a801",
                   "data/characters/")),
    "amp_isaacgymenvs": (
        ("amp_motions/", "NVIDIA-Omniverse/IsaacGymEnvs@aeed298638a1f7b5421b38f5f3cc2d1079b6d9c3",
         "assets/amp/motions/"),
        ("cmu_fbx/", "NVIDIA-Omniverse/IsaacGymEnvs@aeed298638a1f7b5421b38f5f3cc2d1079b6d9c3",
         "isaacgymenvs/tasks/amp/poselib/data/"),
        ("tposes/", "NVIDIA-Omniverse/IsaacGymEnvs@aeed298638a1f7b5421b38f5f3cc2d1079b6d9c3",
         "isaacgymenvs/tasks/amp/poselib/data/"),
        ("amp_motions-acknowledgement.txt",
         "NVIDIA-Omniverse/IsaacGymEnvs@aeed298638a1f7b5421b38f5f3cc2d1079b6d9c3",
         "assets/licenses/amp_motions-acknowledgement.txt")),
}
CURATED = ("PROVENANCE.md",)


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _source(name: str, rel: str, per_file: dict[str, tuple[str, str]]) -> tuple[str, str]:
    if rel in per_file:
        return per_file[rel]
    if rel in CURATED:
        return "", ""
    for local, repo, remote in SOURCE_RULES.get(name, ()):
        if local == rel:  # a single renamed file
            return repo, remote
        if local.endswith("/") or not local:
            if rel.startswith(local):
                return repo, remote + rel[len(local):]
    return "", ""


def _listed_sources(folder: Path) -> dict[str, tuple[str, str]]:
    """Per-file sources from a curator's CSV (cmu_amc_large: manifest.csv and skeletons.csv)."""
    sources = {}
    for listing in ("manifest.csv", "skeletons.csv"):
        if (folder / listing).is_file():
            with open(folder / listing, newline="", encoding="utf-8") as f:
                for row in csv.DictReader(f):
                    sources[row["file"]] = (f"{row['source_repo']}@{row['source_commit']}", row["source_path"])
    return sources


def manifest_entries(name: str, folder: Path) -> list[Entry]:
    per_file = _listed_sources(folder) if not SOURCE_RULES.get(name) else {}
    entries = []
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        rel = path.relative_to(folder).as_posix()
        repo, remote = _source(name, rel, per_file)
        entries.append(Entry(rel, path.stat().st_size, sha256_of(path), repo, remote))
    return entries


def main(argv: list[str]) -> int:
    root = Path(argv[0])
    for dataset in DATASETS.values():
        folder = root.joinpath(*dataset.folder)
        if folder.is_dir():
            entries = manifest_entries(dataset.name, folder)
            write_manifest(MANIFESTS / f"{dataset.name}.tsv", entries)
            print(f"{dataset.name}: {len(entries)} files, {sum(not e.source for e in entries)} without a source")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
