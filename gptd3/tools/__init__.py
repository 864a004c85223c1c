"""Developer tools run by hand (``python -m gptd3.tools.<name>``); nothing in the pipeline imports them."""
