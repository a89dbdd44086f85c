"""CasADi's own C for the same step: moved to ``rftc.verification.pil.casadi_step`` (the
sign-off table of the Cortex-M targets measures it too); the benchmarks import it from here."""

from rftc.verification.pil.casadi_step import FUNCTION, generate, implicit_update, pow_terms, step_function

__all__ = ["FUNCTION", "generate", "implicit_update", "pow_terms", "step_function"]
