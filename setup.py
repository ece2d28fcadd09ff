"""The optional C kernels (worker/repair/topology/_kernels.c); everything else is in pyproject.toml.

``optional=True``: without a C compiler the install still succeeds and the numpy path runs
(worker/repair/topology/kernels.py). An editable install (``pip install -e .``, ``make``) builds the
module in place; a plain checkout builds it with ``python setup.py build_ext --inplace``.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "worker.repair.topology._kernels",
            ["worker/repair/topology/_kernels.c"],
            optional=True,
            # every product and difference rounded on its own, as numpy's are (stl_fill's cross products)
            extra_compile_args=["-ffp-contract=off"],
        )
    ]
)
