"""bayes_featsel: feature selection for action priors (placeholder during set-up)."""
