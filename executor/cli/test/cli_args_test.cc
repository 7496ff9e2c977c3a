// cli_args_test.cc -- the shared command-line value parsers (executor/cli/cli_args.h):
// each takes the whole string and refuses what a tool must not run with.
#include <gtest/gtest.h>

#include <cmath>

#include "cli_args.h"

TEST(CliArgs, DoubleTakesTheWholeString)
{
    double v = 7;
    EXPECT_EQ(cli_double("1.5", &v), 0);
    EXPECT_EQ(v, 1.5);
    EXPECT_EQ(cli_double("-2e-3", &v), 0);
    EXPECT_EQ(v, -2e-3);
    v = 7;
    for (const char *bad : {"", "1.5x", "x", "nan", "inf", "-inf", "1e999", " 1", "1 "}) {
        EXPECT_EQ(cli_double(bad, &v), -1) << bad;
        EXPECT_EQ(v, 7) << bad;  // untouched on refusal
    }
    EXPECT_EQ(cli_double(nullptr, &v), -1);
}

TEST(CliArgs, DoubleInRange)
{
    double v = 0;
    EXPECT_EQ(cli_double_in("0.5", 0, 1, &v), 0);
    EXPECT_EQ(cli_double_in("1", 0, 1, &v), 0);
    EXPECT_EQ(cli_double_in("1.0001", 0, 1, &v), -1);
    EXPECT_EQ(cli_double_in("-0.1", 0, 1, &v), -1);
}

TEST(CliArgs, UnsignedDecimalNoSign)
{
    unsigned long v = 9;
    EXPECT_EQ(cli_ulong("42", 1, 100, &v), 0);
    EXPECT_EQ(v, 42u);
    for (const char *bad : {"0", "101", "-1", "+1", " 1", "1x", "", "0x10", "99999999999999999999999"})
        EXPECT_EQ(cli_ulong(bad, 1, 100, &v), -1) << bad;
    EXPECT_EQ(v, 42u);
}

TEST(CliArgs, UnsignedCSyntax)
{
    unsigned long v = 0;
    EXPECT_EQ(cli_ulong_c("0x6065", 0xFFFF, &v), 0);
    EXPECT_EQ(v, 0x6065u);
    EXPECT_EQ(cli_ulong_c("12", 0xFF, &v), 0);
    EXPECT_EQ(v, 12u);
    EXPECT_EQ(cli_ulong_c("0x10000", 0xFFFF, &v), -1);
    EXPECT_EQ(cli_ulong_c("-1", 0xFFFF, &v), -1);
    EXPECT_EQ(cli_ulong_c("0xZ", 0xFFFF, &v), -1);
}

TEST(CliArgs, DoubleList)
{
    double v[6] = {0};
    EXPECT_EQ(cli_double_list("1,2.5,-3", v, 6), 3);
    EXPECT_EQ(v[0], 1);
    EXPECT_EQ(v[1], 2.5);
    EXPECT_EQ(v[2], -3);
    EXPECT_EQ(cli_double_list("1", v, 6), 1);
    EXPECT_EQ(cli_double_list("1,2,3,4,5,6,7", v, 6), -1);  // more than max
    for (const char *bad : {"", "1,", ",1", "1,,2", "1;2", "1,nan", "1,x"}) EXPECT_EQ(cli_double_list(bad, v, 6), -1) << bad;
}
