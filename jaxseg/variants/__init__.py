"""The paper's variants beyond its main path: random-forest posteriors (forest, scikit-learn)
and extra candidates, or models that know more objects than a data set shows (extras)."""
