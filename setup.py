"""The optional C extension for the keyed draws (everything else is in pyproject.toml).

``optional=True``: where no C compiler is, or the build fails, the install goes on
without it and ``commserver.core.draws`` uses its pure-Python ``Keyed`` (the same
numbers, slower; ``draws.COMPILED`` tells which one is in use).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "commserver.core._draws",
            sources=["src/commserver/core/_draws.c"],
            optional=True,
        )
    ]
)
