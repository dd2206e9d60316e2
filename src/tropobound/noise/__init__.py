"""Noise models (Table 1), the bounds fitted with them, the Kalman check, Allan variance."""
