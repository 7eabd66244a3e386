"""Checks on the HTML that bellkit's objects show in a notebook: balanced tags, no script, text."""

from html.parser import HTMLParser

VOID = {"br", "meta", "img", "hr", "input", "col"}


class Balanced(HTMLParser):
    """Fails on a tag closed out of order, and records the text."""

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.text: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, (tag, self.stack)
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def parse(html: str) -> Balanced:
    """Parse ``html``, checking every tag is closed in order and none is a script."""
    p = Balanced()
    p.feed(html)
    p.close()
    assert p.stack == [], p.stack
    assert "script" not in p.tags, "a notebook view must need no JavaScript"
    return p
