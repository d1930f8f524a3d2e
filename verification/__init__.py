"""The verification suite as data (suite.toml, paper.toml), installed as the package
``stokesfil.verification_suite``; stokesfil reads it with importlib.resources."""
