"""The application layer: a supervisor, a store and a source wired together.

``runner`` feeds a stream to a supervisor and keeps its permanent record in the
store (checkpointed, resumable); ``commands`` and ``acknowledge`` carry the
operator's actions through the store to a running supervisor; ``provenance``
records a run's input. Below it, the supervisor knows nothing of the store and
the store nothing of how a run is wired.
"""
