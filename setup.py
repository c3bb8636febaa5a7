"""comanip_ros for pip, anywhere: everything but the generated ROS interface classes (comanip_ros.msg, .srv: their
definitions in comanip_ros/interfaces/ ship as package data), which only colcon builds (CMakeLists.txt: an
ament_cmake package, which does not run this file).

In a ROS environment (ROS_DISTRO set) the dependencies come from package.xml through rosdep, so none are
declared to setuptools; elsewhere the core pulls Pinocchio (`pin`) and numpy from PyPI.

Two compiled kernels, plain C on Python's buffer protocol (no numpy headers), are built where a C compiler
and Python's headers are: the torque-limit zonotope's (comanip_ros/feasible/_zonotope_kernel.c) and the
cycle's linear algebra (comanip_ros/core/_cycle_kernel.c). They are optional: where they cannot be built
the install goes on without them and the package uses its numpy code, which gives the same results at a
higher cost (`comanip_ros.feasible.zonotope.compiled()`, `comanip_ros.core.kernel.compiled()`).
"""

import os
from glob import glob

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

package_name = "comanip_ros"

# scipy: the convex programmes of the paper's figures; highspy: the friction set's LPs (HiGHS, one model
# kept between LPs; without it scipy's HiGHS, twenty times slower)
core_requires = ["numpy>=1.23", "pin>=3.1", "pyyaml>=5.4", "scipy>=1.8", "highspy>=1.7"]
bag_requires = ["rosbags>=0.10", "matplotlib>=3.5", "tqdm>=4.60"]
demo_requires = bag_requires + ["example-robot-data>=4.1"]
# comanip analyze --format parquet. pyarrow 26 refuses to import under numpy 1.x (Ubuntu 24.04's 1.26, the
# jazzy-numpy CI leg) and declares no numpy requirement pip could resolve against: 16 to 25 run with both.
parquet_requires = ["pyarrow>=16,<26"]
# comanip analyze --executor: a fleet's bags as tasks of a dask.distributed cluster.
dask_requires = ["dask[distributed]>=2024.8"]
# pycapacity: independent truth for the feasible sets (its hyper-plane shifting and convex hull methods).
# ruff and mypy: test/test_lint.py runs them on comanip_ros/ (rules in pyproject.toml); pinned to a minor version,
# since each release adds rules and checks, and a finding must come from a change of the code.
lint_requires = ["ruff>=0.17,<0.18", "mypy>=2.5,<2.6"]
test_requires = ["pytest>=7", "pycapacity>=2.1"] + demo_requires + parquet_requires + dask_requires + lint_requires

# Where a kernel cannot be built the install goes on without it, except in CI, which requires them (and
# should show the compiler's error at the install, not a skipped test later).
kernels = [
    Extension(name, sources=[name.replace(".", "/") + ".c"], depends=["comanip_ros/_kernel_buffers.h"],
              optional=os.environ.get("COMANIP_REQUIRE_KERNEL") != "1")
    for name in ("comanip_ros.feasible._zonotope_kernel", "comanip_ros.core._cycle_kernel")
]


class BuildExt(build_ext):
    """gcc and clang (also MinGW's): -O3, which lets them vectorise the loops over the facet pairs, and
    no fused multiply-adds (gcc's default where the target has them): the kernel then rounds as numpy's
    element-wise code does, so that signs of values near zero (which order vertices) come out the same.
    No -ffast-math. MSVC: its defaults (/O2, /fp:precise, which does not contract)."""

    def build_extensions(self) -> None:
        if self.compiler.compiler_type in ("unix", "mingw32", "cygwin"):
            for extension in self.extensions:
                extension.extra_compile_args = ["-O3", "-ffp-contract=off"]
        super().build_extensions()

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "benchmarks"]),
    # the interface definitions (rosidl builds them under colcon; the bag tools register them with rosbags)
    package_data={package_name: ["interfaces/msg/*.msg", "interfaces/srv/*.srv"]},
    ext_modules=kernels,
    cmdclass={"build_ext": BuildExt},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/examples", glob("examples/*.yaml")),
        ("share/" + package_name + "/rviz", glob("rviz/*.rviz")),
        ("share/" + package_name + "/foxglove", glob("foxglove/*.json")),
    ],
    python_requires=">=3.10",
    install_requires=[] if os.environ.get("ROS_DISTRO") else core_requires,
    extras_require={"bag": bag_requires, "demo": demo_requires, "parquet": parquet_requires, "dask": dask_requires,
                    "test": test_requires},
    zip_safe=False,  # a compiled module
    maintainer="comanip_ros maintainers",
    maintainer_email="maintainers@users.noreply.github.com",
    description="CoM dynamic manipulability ellipsoid and balance metrics for ROS 2 legged robots",
    license="BSD-3-Clause",
    # entry_points: setup.cfg's console_scripts (CMakeLists.txt installs them for colcon too)
)
