"""``stagedecouple explore``: a local web app that shows a design live.

:mod:`~stagedecouple.explore.compute` is the one function of the controls (the
package's kernel, no web library); :mod:`~stagedecouple.explore.app` lays out
the Bokeh document (controls, Bode plots, step test, motor forces) and
:mod:`~stagedecouple.explore.server` serves it on localhost. Bokeh is the
optional extra ``explore``; nothing imports it until the app is served.
"""
