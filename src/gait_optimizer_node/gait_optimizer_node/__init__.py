"""The four gait optimisers of Wehner & Bennewitz (2011) plus CMA-ES, the OptimizeGait action server, the optimize client, the graph launcher and the offline studies."""
