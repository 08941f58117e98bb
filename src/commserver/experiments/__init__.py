"""Experiments: scenario files, headless batch runs and sweeps over the pure core.

``scenario`` parses and checks a file, ``timeline`` schedules its [[at]] entries,
``batch`` drives a ``CommSystem`` tick by tick with no sockets, ``sweep`` runs a grid
of settings and seeds on a process pool, ``plot`` draws the results, ``serve`` plugs
a scenario's timeline into the TCP server's clock.
"""
