"""URDF import (`taskspace add-robot`), one module per stage; `import_robot` is the entry point.

Stages, in the order `import_robot` (`pipeline.py`) runs them:
- parse: `tscli.kinematics.urdf.parse_urdf`, the one URDF parser (links, joints, tree);
  `srdf.py` reads MoveIt's SRDF when one is given (planning chain, home state, disabled pairs);
- chain: `chain.py` picks base, tip and the joints between;
- meshes/simplify: `meshes.py` resolves and reads each link's collision geometry, `simplify.py`
  turns it into one small enclosing mesh of convex pieces per link;
- pack building: `pack_urdf.py` writes the pack's URDF (off-chain geometry baked in),
  `pack_builder.py` measures a staged folder into a validated pack (also used by the pack
  generators);
- analysis: `analysis.py` samples the allowed-collision pairs, reach and home pose.
"""

from tscli.importer.pipeline import DEFAULT_CHECK_SAMPLES, ImportOptions, ImportReport, import_robot

__all__ = ["DEFAULT_CHECK_SAMPLES", "ImportOptions", "ImportReport", "import_robot"]
