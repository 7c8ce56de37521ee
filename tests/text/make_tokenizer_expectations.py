#!/usr/bin/env python3
"""Prints the expected tokenizer results used in tokenizer_test.cc.

Not run by the tests: it documents where the hard-coded expectations come
from. They are the output of the reference implementation, Hugging Face's
slow (pure Python) BertTokenizer (transformers 4.x), on tests/text/data/
tiny_vocab.txt and, when given, on the default model's vocab.txt:

    python3 make_tokenizer_expectations.py [REAL_VOCAB_TXT] > expectations.inc
"""
import os
import sys
import unicodedata

from transformers import BertTokenizer

HERE = os.path.dirname(os.path.abspath(__file__))

CASES = [
    "Hello, World!",
    "Héllo wörld, naïve café Ångström",
    "unaffable playing played plays",
    "",
    "  \t\n  ",
    "a" * 101,
    "a" * 100,
    "xyzzy plays",
    "我喜欢中文",
    "the red chair我喜欢",
    "a.b-c$d don't e.g. \"quoted\" “curly” wait…",
    "a\u0000b\u200bc\u0007d\ufffde\u00adf",
    "ΟΔΟΣ Σ οδοσ",
    "ПРИВЕТ привет",
    "한 한국",
    "İSTANBUL istanbul",
    "STRASSE Straße",
    "the\u00a0red\u3000chair",
    "🙂 ok",
    "ab cd abc abcd bcd",
    "x" * 40,
    "Ａ full width",
    "e\u0301 e\u0301\u0323 ǅ",
]


def cxx_string(s):
    out = []
    for ch in s:
        cp = ord(ch)
        cat = unicodedata.category(ch)
        if ch == '"' or ch == "\\":
            out.append("\\" + ch)
        elif cp < 0x20 or cp == 0x7F or (cat in ("Cc", "Cf", "Zs", "Mn", "Co", "Cs") and ch != " ") or cp == 0xFFFD:
            out.extend("\\%03o" % b for b in ch.encode("utf-8"))
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def emit(name, tok):
    print(f"// {name}: text, basic tokens, word-piece ids")
    print(f"const TokenizerCase {name}[] = {{")
    for text in CASES:
        # BertTokenizer.tokenize() lower-cases one character at a time before
        # its BasicTokenizer runs (so no final-sigma rule); mirror that here.
        basic = tok.basic_tokenizer.tokenize("".join(c.lower() for c in text))
        ids = tok.convert_tokens_to_ids(tok.tokenize(text))
        basic_list = ", ".join(cxx_string(b) for b in basic)
        text_literal = cxx_string(text)
        if "\\000" in text_literal:  # keep the NUL inside the string
            text_literal = f"std::string({text_literal}, {len(text.encode('utf-8'))})"
        print(f"    {{{text_literal},\n     {{{basic_list}}},\n     {{{', '.join(map(str, ids))}}}}},")
    print("};\n")


def main():
    emit("kTinyVocabCases", BertTokenizer(os.path.join(HERE, "data", "tiny_vocab.txt")))
    if len(sys.argv) > 1:
        emit("kRealVocabCases", BertTokenizer(sys.argv[1]))


if __name__ == "__main__":
    main()
