"""One optional module per experiment: plot(df, ctx), table(df), compare(df).

plot draws the figure and returns the files; table gives the numbers shown in the report;
compare gives paper.Comparison objects (empty where the paper has no number for it).
They draw with base.py (FigureContext, pyplot, save) and never import figures.py, which picks
them by name: the imports go figures -> plots/<name> -> plots/base.
"""
