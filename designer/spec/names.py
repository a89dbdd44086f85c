"""The rules for a design name: everything the name becomes must stay distinct and legal.

The name prefixes every C symbol (``paper_step``), its upper case every macro and the
header guard (``PAPER_N``, ``PAPER_H``), and it names files (``paper.h``, ``paper.c``, the
baseline's ``paper_gpic.*``), a folder of ``rftc build`` (``c/paper``) and CMake targets
(``paper``, ``paper_example``). Each rule below keeps one of those from colliding.
"""

from __future__ import annotations

import keyword
import re

from rftc.designer.errors import SpecError

MAX_LENGTH = 40
#: The linear baseline of design X is X + BASELINE_SUFFIX (``rftc build`` writes both).
BASELINE_SUFFIX = "_gpic"

# Lower case only: "paper" and "Paper" would share every macro and the header guard, and
# paper.c / Paper.c are one file on case-insensitive file systems (macOS, Windows).
# No "__" and no trailing "_": the macros NAME_* would then hold "__", which C++ (the
# header is also compiled as C++) reserves.
_PATTERN = re.compile(rf"[a-z](?:[a-z0-9]|_(?=[a-z0-9])){{0,{MAX_LENGTH - 1}}}")

# C99 keywords and macros of <math.h>/<stdbool.h> a header must not collide with, plus
# C++ keywords: the generated header is also compiled as C++.
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while bool true false asm main errno "
    "alignas alignof and and_eq bitand bitor catch char16_t char32_t class compl constexpr "
    "const_cast decltype delete dynamic_cast explicit export friend mutable namespace new noexcept "
    "not not_eq nullptr operator or or_eq private protected public reinterpret_cast static_assert "
    "static_cast template this thread_local throw try typeid typename using virtual wchar_t xor xor_eq "
    "isfinite isnan isinf signbit fpclassify".split()
)
# NAME.h sits on the include path of whoever builds the C (CMake makes its folder PUBLIC):
# a NAME.h named like a header of the C library (C11) or of POSIX.1-2017 replaces it.
SYSTEM_HEADERS = frozenset(
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal "
    "stdalign stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath "
    "threads time uchar wchar wctype "
    "aio cpio dirent dlfcn fcntl fmtmsg fnmatch ftw glob grp iconv langinfo libgen monetary "
    "mqueue ndbm netdb nl_types poll pthread pwd regex sched search semaphore spawn strings "
    "stropts syslog tar termios trace ulimit unistd utime utmpx wordexp".split()
)
# Lower-case target names CMake reserves (CMP0037: cmGlobalGenerator::IsReservedTarget).
CMAKE_RESERVED = frozenset("all help install preinstall clean edit_cache rebuild_cache test package package_source".split())
# Identifiers the C library reserves, which NAME_step, NAME_init, NAME_state and the macros
# NAME_N, NAME_H would enter: C11 7.31 (future library directions: str/mem/wcs/is/to and a
# lower-case letter; E and a digit or an upper-case letter, errno's macros; FE_, LC_, SIG,
# PRI/SCN and x; atomic_, memory_order_, cnd_, mtx_, thrd_, tss_ of <stdatomic.h> and
# <threads.h>), POSIX.1-2017 2.2.2 (pthread_, sem_, mq_, posix_, aio_, lio_, sched_, shm_,
# timer_, clock_) and <resolv.h> (res_init). ``sem`` would declare sem_init beside
# <semaphore.h>'s, ``mtx`` mtx_init beside <threads.h>'s: the header stops compiling.
_RESERVED_PREFIX = re.compile(
    r"(?:str|mem|wcs|is|to)[a-z]|e[a-z0-9]|(?:pri|scn)x|sig"
    r"|(?:fe|lc|atomic|memory_order|cnd|mtx|thrd|tss|pthread|sem|mq|posix|aio|lio|sched|shm|timer|clock|stdc)_|res_$"
)
#: Stems of the fixed files a target writes beside NAME.h and NAME.c (example_main.c:
#: the example; startup.c: the Cortex-M4F target's startup); tests/test_names.py checks
#: every registered target against this.
OTHER_FILES = frozenset({"example_main", "startup"})


def check_name(value: object, field: str = "name") -> str:
    """Return ``value`` when it is a usable design name, else raise SpecError naming the rule."""
    if not isinstance(value, str) or not _PATTERN.fullmatch(value):
        raise SpecError(
            field,
            f"must be a lower-case C identifier: a letter a-z, then up to {MAX_LENGTH - 1} of a-z, 0-9 or single underscores, not ending in _",
            value,
        )
    rules = (
        (value in C_KEYWORDS or keyword.iskeyword(value), "must not be a C keyword or reserved name"),
        (value in SYSTEM_HEADERS, f"must not be the name of a system header: {value}.h would replace <{value}.h>"),
        (value in CMAKE_RESERVED, "must not be a target name CMake reserves (all, clean, help, install, test, package, ...)"),
        (value in OTHER_FILES, f"must not be {value}: rftc generate writes {value}.c of its own (the example or the startup)"),
        (
            _RESERVED_PREFIX.match(value + "_") is not None,
            "must not start like a name the C library reserves (str, mem, wcs, is, to + a letter; e + a letter or digit, errno's E...; "
            "sig; sem, mtx, cnd, thrd, tss, atomic, pthread, posix, mq, aio, sched, timer, clock, res + _, ...)",
        ),
        (value.endswith(BASELINE_SUFFIX), f"must not end in {BASELINE_SUFFIX}: that suffix names the linear baseline of a design"),
    )
    for broken, rule in rules:
        if broken:
            raise SpecError(field, rule, value)
    return value


def name_from(text: str) -> str:
    """A valid design name made from free text (a file name): ASCII, lower case, ≤ 40.

    Letters lose their accents (``été`` → ``ete``); anything else becomes ``_``. The
    result always passes :func:`check_name` (``design`` when nothing usable is left).
    """
    import unicodedata

    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode().lower()
    name = re.sub(r"[^a-z0-9]+", "_", ascii_text).strip("_")
    if name and not name[0].isalpha():
        name = f"d_{name}"
    name = name[:MAX_LENGTH].rstrip("_")
    for candidate in (name, f"{name[: MAX_LENGTH - 7].rstrip('_')}_design", f"d_{name[: MAX_LENGTH - 2]}".rstrip("_") if name else ""):
        try:
            return check_name(candidate)
        except SpecError:
            continue
    return "design"
