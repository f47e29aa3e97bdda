"""One entry point for every motion file format: ``load_motion(path)``."""

from __future__ import annotations

from pathlib import Path

from anima.errors import MalformedFileError
from anima.motion.amp import read_amp_npy
from anima.motion.asf_amc import read_amc, read_asf
from anima.motion.bvh import read_bvh
from anima.motion.deepmimic import read_deepmimic
from anima.motion.motion import Motion
from anima.motion.units import unit_scale

CMU_60HZ_SUBJECTS = {"87", "88", "89"}
STAND_IN_SUBJECT = "08"


def _amc_fps(path: Path) -> float:
    """CMU capture rate from the trial name ("88_01" -> 60 Hz); 120 Hz otherwise."""
    subject = path.stem.split("_")[0]
    return 60.0 if subject in CMU_60HZ_SUBJECTS else 120.0


def find_skeleton_for(path: Path) -> Path | None:
    """An ASF for an AMC, looked up beside it and in ``../asf``: same stem, the subject number, the stem
    without trailing digits, the only ASF there, or else subject 08 (the thesis humanoid's skeleton,
    which RFC uses as the stand-in for subjects whose ASF it does not ship)."""
    folders = [path.parent, path.parent.parent / "asf"]
    subject = path.stem.split("_")[0]
    for folder in folders:
        for name in (path.stem, subject, path.stem.rstrip("0123456789")):
            cand = folder / f"{name}.asf"
            if cand.exists():
                return cand
        asfs = sorted(folder.glob("*.asf")) if folder.is_dir() else []
        if len(asfs) == 1:
            return asfs[0]
        stand_in = folder / f"{STAND_IN_SUBJECT}.asf"
        if stand_in.exists():  # RFC's layout: clips of subjects 05/88/90 played on subject 08
            return stand_in
    return None


def load_motion(path: str | Path, skeleton: str | Path | None = None, fps: float | None = None,
                unit: str | None = None) -> Motion:
    """Read a clip by extension: ``.amc`` (with ``skeleton`` = its ASF, found automatically when next
    to it), ``.bvh``, AMP/ASE poselib ``.npy``, or DeepMimic ``.txt``/``.json`` (``skeleton`` = character
    file, default: a ``characters/humanoid3d.txt`` beside the motions folder). ``fps`` overrides the AMC
    capture rate. ``unit`` is the file's length unit (m, cm, mm, inch, cmu): BVH and ``.npy`` infer it
    from the standing height when None, ASF/AMC default to the CMU unit and DeepMimic to meters."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if unit is not None:
        unit_scale(unit)  # a bad name fails here, before any parsing
    ext = path.suffix.lower()
    if ext == ".amc":
        asf = Path(skeleton) if skeleton else find_skeleton_for(path)
        if asf is None:
            raise MalformedFileError(path, "no ASF skeleton found next to this AMC; pass --skeleton FILE.asf")
        unit = unit or "cmu"
        return read_amc(path, read_asf(asf, unit), fps=fps or _amc_fps(path), unit=unit).depth_first()
    if ext == ".bvh":
        return read_bvh(path, unit=unit).depth_first()
    if ext == ".npy":
        return read_amp_npy(path, unit=unit)
    if ext in (".txt", ".json"):
        char = Path(skeleton) if skeleton else path.parent.parent / "characters" / "humanoid3d.txt"
        if not char.exists():
            raise MalformedFileError(path, "no DeepMimic character file found; pass --skeleton CHARACTER")
        return read_deepmimic(path, char, unit or "m")
    raise MalformedFileError(path, f"unknown motion format {ext!r} (expected .amc, .bvh, .npy, .txt/.json)")
