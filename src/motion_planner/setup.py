from setuptools import Extension, find_packages, setup

package_name = "motion_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # the compiled blend recursion (plain C99, no dependencies); optional: without a C compiler the package
    # runs its numpy path, the reference, which computes the same to a few ulps
    ext_modules=[Extension("motion_planner._kernels", ["motion_planner/_kernels.c"], optional=True)],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    # data files that live inside the Python package (skeleton maps, default models)
    package_data={package_name: ["data/*", "data/**/*"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Gesture pipeline maintainers",
    maintainer_email="maintainers@gesture-robotics.org",
    description="See package.xml",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "motion_planner_node = motion_planner.planner_node:main",
            "jtc-check-bag = motion_planner.jtc_bag_check:main",
        ],
    },
)
