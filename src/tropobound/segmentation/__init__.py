"""Quasi-stationary segments and their classification (Section 3, 5.1.1, Appendix A)."""
