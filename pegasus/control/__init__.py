"""Controllers: the sliding mode with H-infinity attenuator, its synthesis, baselines."""
