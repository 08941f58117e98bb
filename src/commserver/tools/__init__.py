"""Long-running reliability tools: the fuzzer and the soak (``scripts/fuzz``, ``scripts/soak``)."""
