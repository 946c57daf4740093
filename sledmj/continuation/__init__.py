"""Continuation of periodic gallops (pseudo-arclength, :mod:`.arclength`)."""
