from glob import glob

from setuptools import Extension, find_packages, setup

package_name = "gesture_motion"
# The character stays in the repository's top-level urdf/ folder (beside its generator); it is installed
# from there, by a path relative to this folder, to share/gesture_motion/urdf (gesture_motion.character).
TOP = "../../"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # the compiled limits-filter recursion (plain C99, no dependencies); optional: without a C compiler the
    # package runs its numpy path, which computes the same floats
    ext_modules=[Extension("gesture_motion._kernels", ["gesture_motion/_kernels.c"], optional=True)],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/urdf", sorted(glob(TOP + "urdf/*.urdf") + glob(TOP + "urdf/*.yaml"))),
    ],
    # skeleton maps live inside the Python package (found with importlib.resources)
    package_data={package_name: ["data/skeletons/*.yaml"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Gesture pipeline maintainers",
    maintainer_email="maintainers@gesture-robotics.org",
    description="See package.xml",
    license="Apache-2.0",
)
