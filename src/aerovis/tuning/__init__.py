"""Adapting a pipeline to footage: mask ranges from a marked object, parameters from truth."""
