// Strict decimal numbers for text files: [+-]digits[<point>digits][(e|E)[+-]digits], nothing
// else (no locale, hex, leading '.', trailing point or surrounding blanks). std::strtod is not
// used: it accepts hex, nan and inf, and follows the locale.
#pragma once

#include <cstddef>
#include <cstdint>

namespace lmpc::app {

enum class DecimalKind : std::uint8_t {
  Number,    // value is finite
  Overflow,  // the syntax is right, the value overflows double
  Word,      // nan, inf or infinity (any case, optional sign)
  Syntax,    // not a number
};

struct DecimalRead {
  DecimalKind kind = DecimalKind::Syntax;
  double value = 0;
};

// The whole of text[0, len) as one number with `point` as the decimal mark. The value is
// correctly rounded when its significant digits fit 53 bits and |exponent| <= 22; otherwise it
// goes through long double (within an ulp where that has a 64-bit or wider mantissa: x86-64,
// aarch64). Significant digits beyond 19 are dropped (1e-19 relative at most); a value below
// 1e-330 is 0.
DecimalRead readDecimal(const char* text, std::size_t len, char point = '.');

}  // namespace lmpc::app
