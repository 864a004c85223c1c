"""The Gaussian-process dynamics models (GPyTorch) and their closed-form predictor."""
