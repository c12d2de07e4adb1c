"""gac_runtime: real-time geometric admittance control for contact-rich manipulation."""

__version__ = "0.3.0.dev0"
