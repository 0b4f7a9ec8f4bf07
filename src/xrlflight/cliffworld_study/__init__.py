"""The CliffWorld study of the thesis (drDQN and drDSARSA, exact values).

One job per module: ``protocol`` (StudyConfig, the states and comparisons of the thesis's
figures, Figure 3.9), ``training`` (the compiled evaluation, the Q-table, training one method's
runs), ``analysis`` (policies, Q errors, convergence, explanations, claims; the summary, the
JSON report and the text), ``figures`` (figures 3.4-3.30) and ``study`` (``run_study``: all of
it in order, written to a folder). docs/cliffworld-study.md is the manual.
"""
