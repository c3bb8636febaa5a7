"""The paper's illustrative planar chains (comanip_ros.core.planar), for the tests."""

from comanip_ros.core.planar import planar_chain, planar_chain_urdf

__all__ = ["planar_chain", "planar_chain_urdf"]
