#!/usr/bin/env python3
"""Regenerate the layout fixtures layout_*.tir from scenes/tyres/205_55R16.tir.

Each fixture holds the same data in one layout (tests/layouts.rs checks it); run this
after changing the shipped file:  python3 crates/carvib-tyre/tests/data/make_layouts.py
"""
import decimal
import os
import re
HERE = os.path.dirname(os.path.abspath(__file__))
src = open(os.path.join(HERE, '../../../../scenes/tyres/205_55R16.tir')).read()
lines = src.split('\n')
if lines[-1] == '': lines = lines[:-1]
D = HERE + '/'
HDR = "! carvib-tyre test fixture: scenes/tyres/205_55R16.tir in another layout ({}); same data.\n"

def write(name, text, what, crlf=False):
    text = HDR.format(what) + text
    if crlf:
        text = text.replace('\n', '\r\n')
    open(D + name, 'w', newline='').write(text)

# 1. SHAPE without the {radial width} header line (MF 5.x fitting-tool files)
out = [l for l in lines if l.strip() != '{radial width}']
write('layout_shape_noheader.tir', '\n'.join(out) + '\n', '[SHAPE] rows without a {radial width} header')

# 2. comments anywhere
out = []
for i, l in enumerate(lines):
    if l.startswith('[') and not l.startswith('[SHAPE'):
        l = l + ('  $ section ' + l.strip('[]').lower() if i % 2 else '!' + l.strip('[]'))
    elif '$' in l and '=' in l:
        code, com = l.split('$', 1)
        k = i % 4
        if k == 0:
            l = code.rstrip() + ' !' + com            # ! trailing
        elif k == 1:
            l = code.rstrip() + '$' + com.strip()      # no blank before $
        elif k == 2:
            l = code.rstrip() + '\t$ x = ' + "'q'" + com   # comment holding = and quotes
        else:
            l = code.rstrip() + ' ! it\'s $ both'      # apostrophe and $ inside a ! comment
    elif '=' in l and i % 3 == 0:
        l = l + ' ! trailing'
    out.append(l)
    if '=' in l and i % 7 == 0:
        out.append('   $ indented full-line comment with KEY = value inside')
    if '=' in l and i % 11 == 0:
        out.append('\t! tab-indented ! comment')
out = [('{radial width}   $ header comment' if l.strip() == '{radial width}' else l) for l in out]
write('layout_comments.tir', '\n'.join(out) + '\n', '$ and ! comments anywhere')

# 3. quoted and unquoted strings
rep = {"FILE_TYPE                = 'tir'": 'FILE_TYPE                = "tir"',
       "FILE_FORMAT              = 'ASCII'": 'FILE_FORMAT              = ASCII',
       "LENGTH                   = 'meter'": "LENGTH                   = meter",
       "FORCE                    = 'newton'": 'FORCE                    = "newton"',
       "MASS                     = 'kg'": "MASS                     = kg",
       "TYRESIDE                 = 'LEFT'": 'TYRESIDE                 = "LEFT"',
       }
out = []
for l in lines:
    for a, b in rep.items():
        if l.startswith(a):
            l = b + l[len(a):]
    out.append(l)
t = '\n'.join(out) + '\n'
for a, b in rep.items():
    assert b in t, b
write('layout_quotes.tir', t, 'single-quoted, double-quoted and unquoted strings')

# 4. Fortran D exponents
num = re.compile(r'(=\s*)([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)(?=\s|$)')
def fort(s, k):
    d = decimal.Decimal(s)
    sign, digits, exp = d.as_tuple()
    ds = ''.join(map(str, digits)).lstrip('0') or '0'
    e = len(ds) + exp if ds != '0' else 0
    letter = 'D' if k % 2 else 'd'
    return ('-' if sign else '') + '0.' + ds + letter + ('%+03d' % e)
out = []
for i, l in enumerate(lines):
    code = l.split('$', 1)
    m = num.search(code[0])
    if m and i % 5 != 0:
        l = l[:m.start(2)] + fort(m.group(2), i) + l[m.end(2):]
    out.append(l)
# table rows too
out = [re.sub(r'^ 0\.99    0\.45', ' 0.99D+00 0.45d0', l) for l in out]
write('layout_fortran.tir', '\n'.join(out) + '\n', 'Fortran D exponents (0.3165D+00, 0.22d+06)')

# 5. Windows line ends, trailing blanks
out = [l + ('  \t' if i % 3 == 0 else '') for i, l in enumerate(lines)]
write('layout_crlf.tir', '\n'.join(out) + '\n', 'Windows CRLF line ends, trailing blanks', crlf=True)

# 6. keys and sections in any case, tabs, blank lines, indentation
out = []
for i, l in enumerate(lines):
    if l.startswith('['):
        name = l.strip('[]')
        l = '[' + (name.lower() if i % 2 else name.title()) + ']'
    elif '=' in l and not l.startswith(('$', '!')):
        key, rest = l.split('=', 1)
        key = key.strip()
        key = key.lower() if i % 2 else key.capitalize()
        l = ('\t' if i % 3 == 0 else '') + key + '\t=\t' + rest.strip() + ('\t ' if i % 4 == 0 else '')
    out.append(l)
    if i % 9 == 0:
        out.append('')
        out.append('   \t ')
write('layout_case_tabs.tir', '\n'.join(out) + '\n', 'keys and [SECTION] names in any case, tabs, blank lines')

# 7. all at once: what MF 5.x fitting tools write
out = []
for i, l in enumerate(lines):
    if l.strip() == '{radial width}':
        continue
    if l.startswith('['):
        l = l.lower()
    elif '=' in l and not l.startswith(('$', '!')):
        code, *com = l.split('$', 1)
        key, rest = code.split('=', 1)
        v = rest.strip()
        m = re.fullmatch(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?', v)
        if m:
            v = fort(v, 1)
        elif v.startswith("'"):
            v = v.strip("'")
        l = key.strip().lower() + '=' + v + ('  ! ' + com[0].strip() if com else '')
    elif l.startswith('$'):
        l = '!' + l[1:]
    out.append(l.rstrip() + ' ')
write('layout_mixed.tir', '\n'.join(out) + '\n', 'all at once: CRLF, lower case, D exponents, ! comments, unquoted strings, SHAPE without header', crlf=True)
