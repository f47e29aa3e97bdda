"""Universal motion tracker: a motion library, hard-negative sampling, one policy for any clip."""
