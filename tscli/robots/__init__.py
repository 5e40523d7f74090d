"""Robot packs: the on-disk description of one robot, and the registry that finds them."""

from tscli.robots.pack import Capsule, Datasheet, LinkCollision, RobotPack, load_pack

__all__ = ["Capsule", "Datasheet", "LinkCollision", "RobotPack", "load_pack"]
