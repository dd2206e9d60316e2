"""Spectral estimation: gapped ACFs, the Langel window, Eq. 11-13 PSDs, periodograms, the envelope (Eq. 19)."""
