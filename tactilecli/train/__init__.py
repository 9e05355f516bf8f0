"""tactilecli.train"""
