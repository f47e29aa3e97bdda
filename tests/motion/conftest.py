from anima.paths import MOCAP_ASSETS

WALK_AMC = MOCAP_ASSETS / "02_01.amc"
SKELETON_08 = MOCAP_ASSETS / "08.asf"
