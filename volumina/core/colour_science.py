"""colour-science for core, imported on first use: its import takes a third of a second
(it loads its plotting package too), which every command-line start would pay, and it
warns that matplotlib is absent (Volumina does not plot with it): a warning not for our
users. ``colour`` here stands for the package: ``colour.XYZ_to_Lab(...)``."""
import warnings


class _Colour:
    _package = None

    def __getattr__(self, name):
        if _Colour._package is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                import colour as package
            _Colour._package = package
        return getattr(_Colour._package, name)


colour = _Colour()
