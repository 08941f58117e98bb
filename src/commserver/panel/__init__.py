"""The web panel: plain HTML, CSS and JavaScript served by server/http.py."""
