"""The clinic: the rehab trainer for a hand therapist, across sessions (issue 27, docs/clinic.md).

A web app served by ``handctl clinic serve``: patients and their profiles, programs (what is
prescribed, what is due), sessions run on the hand through the same loop as ``handctl session``
(with a live view and pause, resume, skip and stop), every session's log imported into a database,
history, progress charts and reports. The JSONL session log stays the source of truth.

Parts, one job each: ``db`` and ``schema`` (the database and its migrations), ``security``,
``users``, ``records``, ``programs``, ``importer``, ``history``, ``forms``, ``worker`` and ``runs``
(sessions on the hand), ``charts``, ``reports``, ``pdf``, ``web`` (the guards of every request),
``pages`` and ``server``.

Ranked above rehab and live, below commands: may import rehab, play and everything below them.
The web framework and the PDF writer are the optional ``[clinic]`` extra, imported only by
``web``, ``pages``, ``server`` and ``pdf``.
"""
