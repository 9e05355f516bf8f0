"""tactilecli.dataset"""
