"""colour-science, imported once for core: it warns at import that matplotlib is absent
(Volumina does not plot with it), and that warning is not for our users."""
import warnings

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour  # noqa: F401  (re-exported)
