"""Pictures of a run: the rerun recording or viewer (``rerun_sink``) and matplotlib figures
(``figures``). The algorithms never call these: the pipeline hands them its results."""
