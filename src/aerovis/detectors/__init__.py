"""Object detectors for the `dnn_detect` stage: model profiles, network loading, decoders."""
