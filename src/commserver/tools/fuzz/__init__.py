"""A structure-aware fuzzer for every endpoint of a live commserver process.

``generate`` makes the inputs (sans I/O, seeded), ``wire`` speaks the framed msgpack
of the three TCP endpoints, ``health`` watches the server, ``run`` drives it all.
"""
