"""Interactive 3-D replays: one self-contained HTML file per run (viser's embedded player).

    scene.py       `Recording`: a viser scene recorded over time → the HTML text
    meshes.py      the robots' link meshes (the packs' visual meshes, decimated), primitives
    simulation.py  `taskspace simulate`'s OUT/replay.html
    episodes.py    `taskspace eval --html`: recorded evaluation episodes
"""
